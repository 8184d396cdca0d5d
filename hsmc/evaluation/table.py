"""The table ``hsmc eval`` prints (without ``--json``): one row per seed, then the median."""

from __future__ import annotations

__all__ = ["format_table"]


def _fmt(v) -> str:
    if v is None:
        return "-"
    if isinstance(v, list):
        return "/".join(f"{x:g}" for x in v)
    return f"{v:.3f}" if abs(v) < 100 else f"{v:,.0f}"


def format_table(result: dict) -> str:
    """One row per run and the median: the columns a reader compares."""
    cols = ["seed", "ari_level1", "ari_top", "contexts_found", "bits_per_step",
            "marginal_bits_per_step", "oracle_bits_per_step", "filter_oracle_bits_per_step",
            "switch_latency", "eta2", "ceiling_ari_top",
            "paper_ari_state", "paper_ari_transition", "hmm_ari", "hmm_ari_3k", "samples_per_s"]
    rows = [[str(r["seed"])] + [_fmt(r[c]) for c in cols[1:]] for r in result["runs"]]
    rows.append(["median"] + [_fmt(result["median"].get(c)) for c in cols[1:]])
    short = ["seed", "ari_l1", "ari_top", "found", "bits", "marginal", "oracle", "f_oracle",
             "latency",
             "eta2", "ceiling", "paper_st", "paper_tr", "hmm", "hmm_3k", "samples/s"]
    widths = [max(len(h), *(len(r[i]) for r in rows)) for i, h in enumerate(short)]
    lines = ["  ".join(h.rjust(w) for h, w in zip(short, widths, strict=True))]
    lines += ["  ".join(c.rjust(w) for c, w in zip(r, widths, strict=True)) for r in rows]
    return "\n".join(lines)
