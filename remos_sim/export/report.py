"""A run's report: contact timelines, penetration and tracking error over time, and the metrics table.

A run directory holds one or more tracked scenes (``SIM.npz``, each with its ``STATS.json`` beside it),
e.g. ``unguided/SIM.npz`` and ``guided/SIM.npz``; each is labelled by its folder (or its file name
where it lies in the run directory itself). The report is Markdown (or HTML) with PNG figures in a
``report_figures/`` folder beside it.
"""

from __future__ import annotations

import dataclasses
import html
import os
import zipfile
from pathlib import Path

import numpy as np

from remos_sim.errors import InputError
from remos_sim.export.plots import (
    ContactTimeline,
    FrameSeries,
    contact_timeline,
    frame_series,
    plot_contact_timeline,
    plot_series,
    save_figure,
)
from remos_sim.export.simdata import SimScene, load_sim
from remos_sim.export.usd import headline_metrics
from remos_sim.fileio import check_output, write_text_atomic


@dataclasses.dataclass(frozen=True)
class RunReport:
    """What `write_report` wrote, with the data behind each figure.

    Attributes:
      path: the report file.
      figures: {name: PNG path}.
      timelines: {run label: contact timeline}; series: {run label: per-frame measures}.
      metrics: {run label: {metric: value}} (the table; STATS.json numbers and SIM-derived summaries).
    """

    path: Path
    figures: dict[str, Path]
    timelines: dict[str, ContactTimeline]
    series: dict[str, FrameSeries]
    metrics: dict[str, dict[str, float]]


def _is_sim(path: Path) -> bool:
    try:
        with zipfile.ZipFile(path) as z:
            return "scene_mjcf.npy" in z.namelist()
    except (zipfile.BadZipFile, OSError):
        return False


def find_runs(run_dir: str | os.PathLike) -> dict[str, Path]:
    """{label: SIM path} of the tracked scenes under `run_dir`, ``unguided`` before ``guided``.

    Raises:
      InputError: where `run_dir` is not a folder or holds no SIM.npz.
    """
    run_dir = Path(run_dir)
    if not run_dir.is_dir():
        raise InputError(f"{run_dir}: not a run directory")
    found = sorted(p for p in run_dir.rglob("*.npz") if _is_sim(p))
    if not found:
        raise InputError(f"{run_dir}: no tracked scene found; expected SIM.npz files from `remos-sim track` "
                         "(e.g. unguided/SIM.npz, guided/SIM.npz)")
    runs: dict[str, Path] = {}
    for p in found:
        rel = p.relative_to(run_dir)
        label = "/".join(rel.parent.parts) if rel.parent.parts else p.stem
        if p.stem not in ("SIM", "sim") and rel.parent.parts:
            label = f"{label}/{p.stem}"
        runs[label] = p
    order = {"unguided": 0, "guided": 1}
    return dict(sorted(runs.items(), key=lambda kv: (order.get(kv[0].split("/")[-1], 2), kv[0])))


def run_metrics(scene: SimScene, series: FrameSeries) -> dict[str, float]:
    """The table's column of one run: summaries of its frames, then its STATS.json numbers."""
    out: dict[str, float] = {}
    for p, e in series.tracking_error_mm.items():
        out[f"sim: {p} tracking error mean [mm]"] = float(e.mean())
    out["sim: person-person penetration max [mm]"] = float(series.person_penetration_mm.max(initial=0.0))
    out["sim: ground penetration max [mm]"] = float(series.ground_penetration_mm.max(initial=0.0))
    c = scene.contacts  # MuJoCo contacts only, not the near ones (contact_near)
    out["sim: frames with person contact"] = float(len(np.unique(c.frame[(c.part2 != "ground") & ~c.near])))
    out["sim: unstable frame"] = float(scene.unstable_frame)
    out.update(headline_metrics(scene.stats))
    return out


def _fmt(v: float | None) -> str:
    if v is None:
        return "-"
    return f"{v:.0f}" if float(v).is_integer() and abs(v) < 1e9 else f"{v:.4g}"


def write_report(run_dir: str | os.PathLike, *, output: str | os.PathLike | None = None,
                 overwrite: bool = False) -> RunReport:
    """Writes the report of `run_dir` (default ``RUN_DIR/report.md``; ``.html`` for HTML)."""
    run_dir = Path(run_dir)
    runs = find_runs(run_dir)
    out = Path(output) if output is not None else run_dir / "report.md"
    if out.suffix.lower() not in (".md", ".html"):
        raise InputError(f"{out}: a report is .md or .html, got {out.suffix or 'no suffix'!r}")
    fig_dir = out.parent / "report_figures"
    safe = {label: label.replace("/", "_") for label in runs}
    fig_paths = {"series": fig_dir / "series.png", **{f"contacts_{safe[k]}": fig_dir / f"contacts_{safe[k]}.png"
                                                      for k in runs}}
    for p in (out, *fig_paths.values()):
        check_output(p, overwrite=overwrite)

    scenes = {label: load_sim(p) for label, p in runs.items()}
    timelines = {label: contact_timeline(s) for label, s in scenes.items()}
    series = {label: frame_series(s) for label, s in scenes.items()}
    metrics = {label: run_metrics(scenes[label], series[label]) for label in runs}
    for label, s in scenes.items():
        fig = plot_contact_timeline(timelines[label], s.fps, title=f"{label}: contacts per body-part pair")
        save_figure(fig, fig_paths[f"contacts_{safe[label]}"], overwrite=overwrite)
    save_figure(plot_series(series), fig_paths["series"], overwrite=overwrite)

    rel = {k: os.path.relpath(p, out.parent) for k, p in fig_paths.items()}
    names = list(dict.fromkeys(k for m in metrics.values() for k in m))
    labels = list(runs)
    title = f"remos_sim report: {run_dir.name}"
    if out.suffix.lower() == ".md":
        lines = [f"# {title}", "", "Runs: " + ", ".join(f"`{k}` ({runs[k].relative_to(run_dir)}, "
                                                        f"{scenes[k].num_frames} frames at {scenes[k].fps:g} fps)"
                                                        for k in labels), ""]
        lines += ["## Metrics", "", "| metric | " + " | ".join(labels) + " |",
                  "|---|" + "---:|" * len(labels)]
        lines += [f"| {n} | " + " | ".join(_fmt(metrics[k].get(n)) for k in labels) + " |" for n in names]
        lines += ["", "## Tracking error and penetration over time", "", f"![series]({rel['series']})", ""]
        lines += ["## Contacts per body-part pair", ""]
        for k in labels:
            lines += [f"### {k}", "", f"![contacts {k}]({rel[f'contacts_{safe[k]}']})", ""]
        text = "\n".join(lines)
    else:
        e = html.escape
        rows = "".join("<tr><td>" + e(n) + "</td>" + "".join(f"<td>{_fmt(metrics[k].get(n))}</td>" for k in labels)
                       + "</tr>" for n in names)
        imgs = "".join(f"<h3>{e(k)}</h3><img src=\"{e(rel[f'contacts_{safe[k]}'])}\">" for k in labels)
        text = (f"<!doctype html><html><head><meta charset=\"utf-8\"><title>{e(title)}</title>"
                "<style>body{font-family:sans-serif;max-width:1000px;margin:auto}td{padding:2px 8px}"
                "td+td{text-align:right}img{max-width:100%}</style></head><body>"
                f"<h1>{e(title)}</h1><h2>Metrics</h2><table><tr><th>metric</th>"
                + "".join(f"<th>{e(k)}</th>" for k in labels) + f"</tr>{rows}</table>"
                f"<h2>Tracking error and penetration over time</h2><img src=\"{e(rel['series'])}\">"
                f"<h2>Contacts per body-part pair</h2>{imgs}</body></html>")
    write_text_atomic(out, text + "\n", overwrite=overwrite)
    return RunReport(out, fig_paths, timelines, series, metrics)
