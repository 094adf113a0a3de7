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


# (key in a row's "physics" dict, column header): physics.plausibility.reaction_report
PHYSICS_COLUMNS = (
    ("inter_person_penetration_mm", "Inter-person pen. (mm) ↓"),
    ("ground_penetration_mm", "Ground pen. (mm) ↓"),
    ("floating_mm", "Floating (mm) ↓"),
    ("foot_skating_mm", "Skating (mm) ↓"),
    ("residual_force_N", "Residual force (N) ↓"),
    ("tracking_error_mm", "Tracking error (mm) ↓"),
    ("fell", "Falls (share) ↓"),
)


def _fmt(v, key: str, ci: float | None = None) -> str:
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "-"
    s = f"{v:.1f}" if key in ("mpjpe",) else f"{v:.2f}" if key in ("mpjve",) else f"{v:.3f}"
    if ci is not None and not math.isnan(ci):
        s += f" ± {ci:.3f}"
    return s


def rows_of(results: Mapping, columns: Sequence[tuple[str, str]] = COLUMNS) -> list[tuple[str, list[str]]]:
    """(method, cells) per row; for PHYSICS_COLUMNS the rows that have physical metrics."""
    out = []
    for name, m in results["rows"].items():
        if columns is PHYSICS_COLUMNS:
            if "physics" in m:
                out.append((name, [f"{m['physics'].get(k, float('nan')):.1f}" for k, _ in columns]))
            continue
        cells = [_fmt(m.get(k), k, m.get("multimodality_ci95") if k == "multimodality" else None) for k, _ in columns]
        out.append((name, cells))
    return out


def has_physics(results: Mapping) -> bool:
    return any("physics" in m for m in results["rows"].values())


def markdown_table(results: Mapping, columns: Sequence[tuple[str, str]] = COLUMNS) -> str:
    """A Markdown table of ``results["rows"]`` ({method: {metric: value}})."""
    head = "| Method | " + " | ".join(h for _, h in columns) + " |"
    sep = "|---|" + "---|" * len(columns)
    lines = [head, sep]
    for name, cells in rows_of(results, columns):
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def _text(results: Mapping, columns: Sequence[tuple[str, str]]) -> str:
    rows = rows_of(results, columns)
    headers = ["Method"] + [h for _, h in columns]
    cols = [[name] + cells for name, cells in rows]
    widths = [max(len(headers[i]), *(len(r[i]) for r in cols)) for i in range(len(headers))]

    def fmt(r: list[str]) -> str:
        return "  ".join(c.ljust(w) if i == 0 else c.rjust(w) for i, (c, w) in enumerate(zip(r, widths, strict=True)))

    return "\n".join([fmt(headers), fmt(["-" * w for w in widths])] + [fmt(r) for r in cols])


def text_table(results: Mapping) -> str:
    """A fixed-width table for the terminal (and the physical metrics below it, where measured)."""
    out = _text(results, COLUMNS)
    if has_physics(results):
        out += "\n\nPhysical plausibility (reactor; simulated: residual force, tracking error)\n"
        out += _text(results, PHYSICS_COLUMNS)
    return out
