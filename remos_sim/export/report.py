"""A run's report: contact timelines, penetration and tracking error over time, and the metrics table.

A run directory holds one or more tracked scenes (``SIM.npz``, each with its ``STATS.json`` beside it),
e.g. ``unguided/SIM.npz`` and ``guided/SIM.npz``; each is labelled by its folder (or its file name
where it lies in the run directory itself). The report covers every sample of each run (see
:mod:`remos_sim.export.summary`): flags in words, a headline table guided against unguided, per-sample
values, provenance, then the figures and every STATS.json number. Markdown links its PNG figures
in a ``<report stem>_figures/`` folder beside it; HTML embeds them.
"""

from __future__ import annotations

import base64
import dataclasses
import html
import os
import tempfile
import zipfile
from pathlib import Path
from typing import Any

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
from remos_sim.export.summary import Metric, RunSummary, Values, compare, key_label, metric, summarize_run
from remos_sim.fileio import check_output, write_text_atomic


@dataclasses.dataclass(frozen=True)
class RunReport:
    """What `write_report` wrote, with the data behind each figure.

    Attributes:
      path: the report file.
      figures: {name: PNG path}.
      timelines: {run label: contact timeline}; series: {run label: per-frame measures}.
      metrics: {run label: {metric: value}} of the SIM file's frames (sample 0).
      summaries: {run label: every sample's metrics, flags and provenance}.
    """

    path: Path
    figures: dict[str, Path]
    timelines: dict[str, ContactTimeline]
    series: dict[str, FrameSeries]
    metrics: dict[str, dict[str, float]]
    summaries: dict[str, RunSummary]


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


def contact_counts(scene: SimScene) -> dict[str, int]:
    """Frames with person-person contacts (MuJoCo's, near ones apart) and with ground contacts, of the
    sample the SIM file's contacts belong to (sample 0)."""
    c = scene.contacts
    ground = (c.part1 == "ground") | (c.part2 == "ground")
    near = c.near
    return {"person_contact_frames": int(len(np.unique(c.frame[~ground & ~near]))),
            "near_contact_frames": int(len(np.unique(c.frame[~ground & near]))),
            "ground_contact_frames": int(len(np.unique(c.frame[ground])))}


def run_metrics(scene: SimScene, series: FrameSeries) -> dict[str, float]:
    """Figures of the SIM file's own frames (sample 0): tracking error, deepest penetration, contacts."""
    out: dict[str, float] = {}
    for p, e in series.tracking_error_mm.items():
        out[f"simulated: {p} tracking error, mean [mm]"] = float(e.mean())
    out["simulated: person-person penetration, max [mm]"] = float(series.person_penetration_mm.max(initial=0.0))
    out["simulated: ground penetration, max [mm]"] = float(series.ground_penetration_mm.max(initial=0.0))
    counts = contact_counts(scene)
    out["simulated: frames with person-person contact (MuJoCo)"] = float(counts["person_contact_frames"])
    out["simulated: frames with near person contact only (within 1 cm)"] = float(counts["near_contact_frames"])
    out["simulated: frames with ground contact"] = float(counts["ground_contact_frames"])
    return out


def summarize_runs(run_dir: str | os.PathLike) -> dict[str, RunSummary]:
    """{label: RunSummary} of the tracked runs under `run_dir` (see :func:`find_runs`)."""
    return {label: summarize_run(load_sim(p)) for label, p in find_runs(run_dir).items()}


def _fmt(v: float | None) -> str:
    """One format for every number: whole numbers as such, else 3 significant digits up to 0.001."""
    if v is None or not np.isfinite(v):
        return "-"
    if float(v).is_integer() and abs(v) < 1e9:
        return f"{v:.0f}"
    a = abs(v)
    return f"{v:.0f}" if a >= 100 else f"{v:.1f}" if a >= 10 else f"{v:.2f}" if a >= 1 else f"{v:.3f}"


def _mean_sd(v: Values | None, key: str = "") -> str:
    if v is None or v.mean is None:
        return "-"
    if key == "reactor_fell":
        return f"{int(v.known.sum())} of {v.known.size}"
    return _fmt(v.mean) if v.known.size < 2 else f"{_fmt(v.mean)} ± {_fmt(v.sd)}"


def _per_sample(v: Values | None) -> str:
    return "-" if v is None else ", ".join(_fmt(x) for x in v.per_sample)


_ARROW = {"lower": "↓", "higher": "↑", "": ""}


def _verdict(m: Metric, d: float) -> str:
    if not m.better or d == 0:
        return _fmt(d)
    good = (d < 0) == (m.better == "lower")
    return f"{'+' if d > 0 else ''}{_fmt(d)} ({'better' if good else 'worse'})"


def _provenance_rows(summaries: dict[str, RunSummary]) -> list[tuple[str, list[str]]]:
    def row(name: str, fn) -> tuple[str, list[str]]:
        return name, [fn(s.provenance) for s in summaries.values()]

    def ckpt(p: dict) -> str:
        return f"{p.get('checkpoint', '-')}" + (f" (sha256 {p['checkpoint_sha256']})" if "checkpoint_sha256" in p
                                                else "")

    def guidance(p: dict) -> str:
        g = str(p.get("guidance", "-"))
        terms = []
        if g in ("spatial", "all"):
            terms.append("spatial" + (f" (gamma {p['gamma']:g})" if "gamma" in p else ""))
        if g in ("contact", "all"):
            cg = p.get("contact_guidance")
            terms.append("contact feedback (" + (", ".join(f"{k} {cg[k]}" for k in ("gamma", "start_t", "sim_at",
                                                                                     "smooth") if k in cg)
                                                 if isinstance(cg, dict) else "default settings") + ")")
        return f"{g}: " + " + ".join(terms) if terms else g

    return [row("checkpoint", ckpt), row("seed", lambda p: str(p.get("seed", "-"))),
            row("samples", lambda p: str(p.get("samples", "-"))),
            row("sampler, steps", lambda p: f"{p.get('sampler', '-')}, {p.get('steps', '-')}"),
            row("guidance", guidance),
            row("versions", lambda p: ", ".join(f"{k} {v}" for k, v in p.get("versions", {}).items() if v))]


def _embed(path: Path) -> str:
    return "data:image/png;base64," + base64.b64encode(path.read_bytes()).decode("ascii")


def write_report(run_dir: str | os.PathLike, *, output: str | os.PathLike | None = None,
                 overwrite: bool = False) -> RunReport:
    """Writes the report of `run_dir` (default ``RUN_DIR/report.md``; ``.html`` for HTML).

    Markdown links its figures in ``<report stem>_figures/`` beside it; HTML embeds them (one
    self-contained file). A contact sheet ``preview.png`` in `run_dir` is shown too.
    """
    run_dir = Path(run_dir)
    runs = find_runs(run_dir)
    out = Path(output) if output is not None else run_dir / "report.md"
    suffix = out.suffix.lower()
    if suffix not in (".md", ".html"):
        raise InputError(f"{out}: a report is .md or .html, got {out.suffix or 'no suffix'!r}")
    safe = {label: label.replace("/", "_") for label in runs}
    names = ["series", *(f"contacts_{safe[k]}" for k in runs)]
    check_output(out, overwrite=overwrite)
    if suffix == ".md":
        fig_dir = out.parent / f"{out.stem}_figures"
        fig_paths = {n: fig_dir / f"{n}.png" for n in names}
        for p in fig_paths.values():
            check_output(p, overwrite=overwrite)
    else:
        tmp = tempfile.TemporaryDirectory()
        fig_paths = {n: Path(tmp.name) / f"{n}.png" for n in names}

    scenes = {label: load_sim(p) for label, p in runs.items()}
    timelines = {label: contact_timeline(s) for label, s in scenes.items()}
    series = {label: frame_series(s) for label, s in scenes.items()}
    metrics = {label: run_metrics(scenes[label], series[label]) for label in runs}
    summaries = {label: summarize_run(s) for label, s in scenes.items()}
    for label, s in scenes.items():
        fig = plot_contact_timeline(timelines[label], s.fps, title=f"{label}, sample 0: contacts per body-part pair")
        save_figure(fig, fig_paths[f"contacts_{safe[label]}"], overwrite=True if suffix == ".html" else overwrite)
    save_figure(plot_series(series), fig_paths["series"], overwrite=True if suffix == ".html" else overwrite)
    sheet = run_dir / "preview.png"

    if suffix == ".md":
        src = {k: os.path.relpath(p, out.parent) for k, p in fig_paths.items()}
        if sheet.is_file():
            src["sheet"] = os.path.relpath(sheet, out.parent)
    else:
        src = {k: _embed(p) for k, p in fig_paths.items()}
        if sheet.is_file():
            src["sheet"] = _embed(sheet)
        tmp.cleanup()
    doc = _document(run_dir, runs, scenes, summaries, metrics, src, safe)
    text = _markdown(doc) if suffix == ".md" else _html(doc)
    write_text_atomic(out, text + "\n", overwrite=overwrite)
    return RunReport(out, fig_paths if suffix == ".md" else {}, timelines, series, metrics, summaries)


@dataclasses.dataclass(frozen=True)
class _Doc:
    """The report's content, written out as Markdown or HTML: a title, paragraphs, bullet lists,
    tables (header, rows) and images (caption, source), in order."""

    title: str
    blocks: list[tuple[str, Any]]


def _document(run_dir: Path, runs: dict[str, Path], scenes: dict[str, SimScene], summaries: dict[str, RunSummary],
              metrics: dict[str, dict[str, float]], src: dict[str, str], safe: dict[str, str]) -> _Doc:
    labels = list(runs)
    b: list[tuple[str, Any]] = []
    b.append(("p", "Runs: " + "; ".join(
        f"{k} ({runs[k].relative_to(run_dir)}: {summaries[k].samples} sample(s), {scenes[k].num_frames} frames "
        f"at {scenes[k].fps:g} fps)" for k in labels)
        + ". Every metric is given for each sample and as mean ± standard deviation over the samples. "
          "Kinematic: the sampled motion itself; simulated: the MuJoCo humanoid tracking it. The figures, the "
          "contact counts and the contact sheet show sample 0."))
    notes: list[str] = [f"{k} {f}" for k in labels for f in summaries[k].flags]
    diff: dict[str, float] = {}
    pair = ("unguided", "guided") if {"unguided", "guided"} <= set(labels) else None
    if pair:
        diff, cmp_notes = compare(summaries[pair[0]], summaries[pair[1]], pair)
        notes += cmp_notes
    b.append(("h2", "Flags"))
    b.append(("ul", notes or ["none: no falls, no instability, every planned contact happened"]))

    keys = list(dict.fromkeys(k for s in summaries.values() for k in s.headline))
    b.append(("h2", "Headline (mean ± sd over samples)"))
    head = ["metric", "kind", "better", *labels] + ([f"{pair[1]} - {pair[0]}"] if pair else [])
    rows = []
    for k in keys:
        m = metric(k)
        row = [m.label, m.kind, _ARROW[m.better], *(_mean_sd(summaries[lb].headline.get(k), k) for lb in labels)]
        if pair:
            row.append(_verdict(m, diff[k]) if k in diff else "-")
        rows.append(row)
    b.append(("table", (head, rows)))
    b.append(("h2", "Per sample (sample 0, 1, ...)"))
    b.append(("table", (["metric", "kind", *labels],
                        [[metric(k).label, metric(k).kind, *(_per_sample(summaries[lb].headline.get(k))
                                                             for lb in labels)] for k in keys])))
    b.append(("h2", "Provenance"))
    b.append(("table", (["", *labels], [[n, *v] for n, v in _provenance_rows(summaries)])))
    b.append(("h2", "Sample 0, frame by frame"))
    mnames = list(dict.fromkeys(n for m in metrics.values() for n in m))
    b.append(("table", (["metric", *labels], [[n, *(_fmt(metrics[k].get(n)) for k in labels)] for n in mnames])))
    if "sheet" in src:
        b.append(("h2", "Contact sheet (the last run, sample 0)"))
        b.append(("img", ("contact sheet", src["sheet"])))
    b.append(("h2", "Tracking error and penetration over time (sample 0)"))
    b.append(("img", ("series", src["series"])))
    b.append(("h2", "Contacts per body-part pair (sample 0)"))
    for k in labels:
        b.append(("h3", k))
        b.append(("img", (f"contacts {k}", src[f"contacts_{safe[k]}"])))
    b.append(("h2", "Every STATS.json number (mean ± sd; per sample)"))
    fkeys = list(dict.fromkeys(k for s in summaries.values() for k in s.full))
    b.append(("table", (["metric", *(f"{lb}: mean ± sd" for lb in labels), *(f"{lb}: per sample" for lb in labels)],
                        [[key_label(k), *(_mean_sd(summaries[lb].full.get(k)) for lb in labels),
                          *(_per_sample(summaries[lb].full.get(k)) for lb in labels)] for k in fkeys])))
    return _Doc(f"remos_sim report: {run_dir.resolve().name}", b)


def _markdown(doc: _Doc) -> str:
    lines = [f"# {doc.title}", ""]
    for kind, x in doc.blocks:
        if kind in ("h2", "h3"):
            lines += [f"{'#' * int(kind[1])} {x}", ""]
        elif kind == "p":
            lines += [x, ""]
        elif kind == "ul":
            lines += [f"- {i}" for i in x] + [""]
        elif kind == "table":
            head, rows = x
            lines += ["| " + " | ".join(head) + " |", "|---|" + "---:|" * (len(head) - 1)]
            lines += ["| " + " | ".join(str(c).replace("|", "\\|") for c in r) + " |" for r in rows] + [""]
        elif kind == "img":
            lines += [f"![{x[0]}]({x[1]})", ""]
    return "\n".join(lines)


def _html(doc: _Doc) -> str:
    e = html.escape
    parts = [f"<!doctype html><html><head><meta charset=\"utf-8\"><title>{e(doc.title)}</title>"
             "<style>body{font-family:sans-serif;max-width:1100px;margin:auto}td,th{padding:2px 8px}"
             "td+td{text-align:right}img{max-width:100%}table{border-collapse:collapse}"
             "tr:nth-child(even){background:#f4f4f4}</style></head><body>", f"<h1>{e(doc.title)}</h1>"]
    for kind, x in doc.blocks:
        if kind in ("h2", "h3", "p"):
            parts.append(f"<{kind}>{e(x)}</{kind}>")
        elif kind == "ul":
            parts.append("<ul>" + "".join(f"<li>{e(i)}</li>" for i in x) + "</ul>")
        elif kind == "table":
            head, rows = x
            parts.append("<table><tr>" + "".join(f"<th>{e(h)}</th>" for h in head) + "</tr>"
                         + "".join("<tr>" + "".join(f"<td>{e(str(c))}</td>" for c in r) + "</tr>" for r in rows)
                         + "</table>")
        elif kind == "img":
            parts.append(f"<img alt=\"{e(x[0])}\" src=\"{e(x[1])}\">")
    parts.append("</body></html>")
    return "".join(parts)
