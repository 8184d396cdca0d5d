"""numba's ``njit`` for the compiled kernels, or a stand-in that leaves them plain Python
(never called then: every kernel has a numpy path) when numba is missing. One place, so
every kernel module agrees on whether the kernels are in use (``COMPILED``)."""

from __future__ import annotations

__all__ = ["COMPILED", "njit"]

try:
    from numba import njit

    COMPILED = True
except ImportError:  # pragma: no cover - numba is a declared dependency
    COMPILED = False

    def njit(*_args, **_kwargs):  # the kernels stay plain Python, and are never called
        return lambda f: f
