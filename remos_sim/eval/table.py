"""The results table laid out like the paper's Table 2 (one row per method, GT first), as text and Markdown."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

# (key in a row's metrics, column header)
COLUMNS = (
    ("mpjpe", "MPJPE (mm) ↓"),
    ("mpjve", "MPJVE (mm) ↓"),
    ("fid_body", "FID ↓ (body)"),
    ("fid_hands", "FID ↓ (hands)"),
    ("diversity", "Div →"),
    ("multimodality", "MModality →"),
)


def _fmt(v, key: str, ci: float | None = None) -> str:
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "-"
    s = f"{v:.1f}" if key in ("mpjpe",) else f"{v:.2f}" if key in ("mpjve",) else f"{v:.3f}"
    if ci is not None and not math.isnan(ci):
        s += f" ± {ci:.3f}"
    return s


def rows_of(results: Mapping) -> list[tuple[str, list[str]]]:
    out = []
    for name, m in results["rows"].items():
        cells = [_fmt(m.get(k), k, m.get("multimodality_ci95") if k == "multimodality" else None) for k, _ in COLUMNS]
        out.append((name, cells))
    return out


def markdown_table(results: Mapping, columns: Sequence[tuple[str, str]] = COLUMNS) -> str:
    """A Markdown table of ``results["rows"]`` ({method: {metric: value}})."""
    head = "| Method | " + " | ".join(h for _, h in columns) + " |"
    sep = "|---|" + "---|" * len(columns)
    lines = [head, sep]
    for name, cells in rows_of(results):
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def text_table(results: Mapping) -> str:
    """A fixed-width table for the terminal."""
    rows = rows_of(results)
    headers = ["Method"] + [h for _, h in COLUMNS]
    cols = [[name] + cells for name, cells in rows]
    widths = [max(len(headers[i]), *(len(r[i]) for r in cols)) for i in range(len(headers))]

    def fmt(r: list[str]) -> str:
        return "  ".join(c.ljust(w) if i == 0 else c.rjust(w) for i, (c, w) in enumerate(zip(r, widths, strict=True)))

    return "\n".join([fmt(headers), fmt(["-" * w for w in widths])] + [fmt(r) for r in cols])
