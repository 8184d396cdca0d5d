"""The package layout: imports run one way between the packages (no package imports one
that imports it back), the core stays pure, and every package is installed."""

from __future__ import annotations

import ast
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
# numpy/scipy only ("hsmc.evaluation.evaluate", the ``hsmc eval`` command, times its runs)
PURE = {"hsmc.core", "hsmc.sim", "hsmc.evaluation.metrics", "hsmc.evaluation.truth",
        "hsmc.evaluation.baseline"}
FORBIDDEN_IN_PURE = {"zenoh", "rerun", "mcap", "threading", "time", "socket", "os", "io"}


def _modules() -> dict[str, Path]:
    """Module name -> file, with bridges/ under its installed name hsmc.bridges."""
    out = {}
    for f in sorted((ROOT / "hsmc").rglob("*.py")) + sorted((ROOT / "bridges").glob("*.py")):
        rel = f.relative_to(ROOT).with_suffix("").parts
        parts = ("hsmc", "bridges", *rel[1:]) if rel[0] == "bridges" else rel
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = f
    return out


def _imports(name: str, path: Path) -> set[str]:
    """Absolute names of every module ``path`` imports (lazy imports included)."""
    is_pkg = path.name == "__init__.py"
    pkg = name if is_pkg else name.rpartition(".")[0]
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            found.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                up = pkg.split(".")[: len(pkg.split(".")) - node.level + 1]
                base = ".".join(up + ([node.module] if node.module else []))
            found.add(base)
            found.update(f"{base}.{a.name}" for a in node.names)
    return found


def _unit(module: str, known: dict[str, Path]) -> str | None:
    """The package (``hsmc.core``...) or top-level module (``hsmc.persist``) of a name."""
    parts = module.split(".")
    if parts[0] != "hsmc" or len(parts) < 2 or ".".join(parts[:2]) not in known:
        return None
    return ".".join(parts[:2])


def _graph() -> dict[str, set[str]]:
    known = _modules()
    graph: dict[str, set[str]] = {}
    for name, path in known.items():
        src = _unit(name, known)
        if src is None:  # hsmc/__init__.py: the public facade
            continue
        for imp in _imports(name, path):
            dst = _unit(imp, known)
            if dst and dst != src:
                graph.setdefault(src, set()).add(dst)
    return graph


def test_imports_run_one_way():
    graph = _graph()
    for a, targets in graph.items():
        for b in targets:
            seen, todo = set(), [b]
            while todo:
                x = todo.pop()
                assert x != a, f"{a} imports {b}, which imports {a} back"
                if x not in seen:
                    seen.add(x)
                    todo.extend(graph.get(x, ()))


def test_the_core_depends_on_nothing_above_it():
    graph = _graph()
    assert graph.get("hsmc.core", set()) <= {"hsmc.persist", "hsmc.events"}
    assert graph.get("hsmc.sim", set()) == set()
    assert graph.get("hsmc.evaluation", set()) <= {"hsmc.core", "hsmc.sim"}
    for leaf in ("hsmc.persist", "hsmc.events", "hsmc.types"):
        assert graph.get(leaf, set()) == set(), leaf


def test_pure_packages_import_no_io_threads_or_clocks():
    for name, path in _modules().items():
        if any(name == p or name.startswith(p + ".") for p in PURE):
            top = {m.split(".")[0] for m in _imports(name, path)}
            assert not top & FORBIDDEN_IN_PURE, (name, top & FORBIDDEN_IN_PURE)


def test_every_package_is_installed():
    conf = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    packages = set(conf["packages"])
    on_disk = {".".join(p.parent.relative_to(ROOT).parts) for p in
               (ROOT / "hsmc").rglob("__init__.py")} | {"hsmc.bridges"}
    assert packages == on_disk
    assert conf["package-dir"] == {"hsmc.bridges": "bridges"}


def test_the_core_uses_only_numpy_scipy_and_numba():
    """The core's third-party imports: numpy, scipy and numba (no scikit-learn estimators,
    whose thread pools and per-call overhead do not belong in the learner's jobs)."""
    import sys

    allowed = {"numpy", "scipy", "numba", "hsmc"}
    for name, path in _modules().items():
        if name == "hsmc.core" or name.startswith("hsmc.core."):
            top = {m.split(".")[0] for m in _imports(name, path)}
            extra = {t for t in top - allowed if t not in sys.stdlib_module_names}
            assert not extra, (name, extra)
