"""The results table laid out like the paper's Table 2 (one row per method, GT first), as text and Markdown.

A cell shows a row's value and, where the row has ``<key>_ci95``, its 95 % interval: ``[low, high]`` (a
bootstrap over clips) or ``± half-width`` (Multimodality's interval over windows)."""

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
    ("inter_person_penetration_unplanned_mm", "Pen. off planned touches (mm) ↓"),
    ("ground_penetration_mm", "Ground pen. (mm) ↓"),
    ("floating_mm", "Floating (mm) ↓"),
    ("foot_skating_mm", "Skating (mm) ↓"),
    ("residual_force_N", "Residual force (N) ↓"),
    ("residual_torque_Nm", "Residual torque (N m) ↓"),
    ("tracking_error_mm", "Tracking error (mm) ↓"),
    ("fell", "Falls (share) ↓"),
)

# (key in a row's "physics" dict, column header): the contact fidelity (physics.fidelity) of the simulation
# ("touch": MuJoCo contacts, "near": within 1 cm too) and of the sampled joints before tracking (kin.)
FIDELITY_COLUMNS = (
    ("contact_recall_touch", "Touch recall ↑"),
    ("contact_precision_touch", "Touch precision ↑"),
    ("contact_recall_near", "Near recall ↑"),
    ("contact_precision_near", "Near precision ↑"),
    ("kin_contact_recall_touch", "Kin. touch recall ↑"),
    ("kin_contact_recall_near", "Kin. near recall ↑"),
)
_SHARES = {k for k, _ in FIDELITY_COLUMNS} | {"fell"}


def _fmt(v, key: str, ci: float | Sequence[float] | None = None) -> str:
    """A cell: the value, then `ci` as `` ± half-width`` (a number) or `` [low, high]`` (a pair)."""
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "-"
    digits = 1 if key in ("mpjpe",) else 2 if key in ("mpjve",) else 3
    s = f"{v:.{digits}f}"
    if isinstance(ci, Sequence) and len(ci) == 2 and not any(math.isnan(c) for c in ci):
        s += f" [{ci[0]:.{digits}f}, {ci[1]:.{digits}f}]"
    elif isinstance(ci, float) and not math.isnan(ci):
        s += f" ± {ci:.3f}"
    return s


def family_columns(results: Mapping) -> tuple[tuple[str, str], ...]:
    """(family, family) for every interaction family some row has in ``mpjpe_by_family``; then, where a row
    has it, ``mpjpe_but_shadow_walk`` (every clip of the other families)."""
    rows = results["rows"].values()
    out = tuple((f, f) for f in sorted({f for m in rows for f in m.get("mpjpe_by_family") or {}}))
    if out and any("mpjpe_but_shadow_walk" in m for m in rows):
        out += (("mpjpe_but_shadow_walk", "all but shadow_walk"),)
    return out


def rows_of(results: Mapping, columns: Sequence[tuple[str, str]] = COLUMNS,
            section: str | None = None) -> list[tuple[str, list[str]]]:
    """(method, cells) per row; with `section` (``"physics"``, ``"mpjpe_by_family"``), the cells of that
    dict of each row, for the rows that have it, to one decimal (a column the dict lacks: the row's own
    metric of that name)."""
    out = []
    for name, m in results["rows"].items():
        if section is not None:
            if m.get(section):
                cis = m.get(f"{section}_ci95") or {}
                out.append((name, [_fmt(m[section].get(k, m.get(k)), "mpjve" if k in _SHARES else "mpjpe",
                                        cis.get(k, m.get(f"{k}_ci95"))) for k, _ in columns]))
            continue
        cells = [_fmt(m.get(k), k, m.get(f"{k}_ci95")) for k, _ in columns]
        out.append((name, cells))
    return out


def has_physics(results: Mapping) -> bool:
    return any("physics" in m for m in results["rows"].values())


def markdown_table(results: Mapping, columns: Sequence[tuple[str, str]] = COLUMNS, section: str | None = None,
                   corner: str = "Method") -> str:
    """A Markdown table of ``results["rows"]`` ({method: {metric: value}}; see :func:`rows_of` for `section`)."""
    head = f"| {corner} | " + " | ".join(h for _, h in columns) + " |"
    sep = "|---|" + "---|" * len(columns)
    lines = [head, sep]
    for name, cells in rows_of(results, columns, section):
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def family_table(results: Mapping) -> str:
    """A Markdown table of MPJPE [mm] per interaction family (one column each) for the rows that have
    ``mpjpe_by_family``; empty where none has."""
    columns = family_columns(results)
    return markdown_table(results, columns, "mpjpe_by_family", "MPJPE (mm) ↓ by family") if columns else ""


def _text(results: Mapping, columns: Sequence[tuple[str, str]], section: str | None = None) -> str:
    return _layout(["Method"] + [h for _, h in columns], [[name] + cells for name, cells in
                                                          rows_of(results, columns, section)])


def fidelity_family_rows(results: Mapping) -> tuple[list[str], list[list[str]]]:
    """(families, [method, "touch / near" recall per family]) for the rows with ``physics_by_family``."""
    fams = sorted({f for m in results["rows"].values() for f in m.get("physics_by_family") or {}})
    rows = []
    for name, m in results["rows"].items():
        if by := m.get("physics_by_family"):
            rows.append([name] + [" / ".join(_fmt((by.get(f) or {}).get(k), "mpjve") for k in
                                             ("contact_recall_touch", "contact_recall_near")) for f in fams])
    return fams, rows


def _layout(headers: list[str], cols: list[list[str]]) -> str:
    widths = [max(len(headers[i]), *(len(r[i]) for r in cols)) for i in range(len(headers))]

    def fmt(r: list[str]) -> str:
        return "  ".join(c.ljust(w) if i == 0 else c.rjust(w) for i, (c, w) in enumerate(zip(r, widths, strict=True)))

    return "\n".join([fmt(headers), fmt(["-" * w for w in widths])] + [fmt(r) for r in cols])


def text_table(results: Mapping) -> str:
    """A fixed-width table for the terminal (and below it MPJPE by interaction family and the physical
    metrics, where measured)."""
    out = _text(results, COLUMNS)
    if families := family_columns(results):
        out += "\n\nMPJPE (mm) by interaction family\n" + _text(results, families, "mpjpe_by_family")
    if has_physics(results):
        out += "\n\nPhysical plausibility (reactor; simulated: residual force, tracking error)\n"
        out += _text(results, PHYSICS_COLUMNS, "physics")
        if any(m.get("physics", {}).get("contact_recall_near") is not None for m in results["rows"].values()):
            out += "\n\nContact fidelity (share of planned frames recalled, of touch frames planned; +-0.15 s)\n"
            out += _text(results, FIDELITY_COLUMNS, "physics")
            fams, rows = fidelity_family_rows(results)
            if fams:
                out += "\n\nContact recall by interaction family (touch / near)\n" + _layout(["Method", *fams], rows)
    return out
