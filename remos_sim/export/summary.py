"""A tracked run summarized over all of its samples: per-sample values, mean and spread, flags in words.

A run (``unguided/``, ``guided/``) is one SIM.npz with its STATS.json. ``remos-sim track --all-samples``
(and the pipeline) track every sampled reaction; STATS.json's ``samples[s]`` then holds sample s's
full statistics (``tracking``, ``kinematic``, ``simulated``, ``contacts``, ``stability``; older files:
its ``tracking`` only). Each metric here is read per sample, so a run of 3 samples gives 3 values, their
mean and their standard deviation, and the comparison of two runs can say where one run's best sample
beats every sample of the other.

Kinematic values are of the sampled motion itself; simulated values are of the MuJoCo humanoid
tracking it. Every metric says which it is.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from remos_sim.export.simdata import SimScene


@dataclasses.dataclass(frozen=True)
class Metric:
    """One headline figure.

    Attributes:
      key: the name in summary.json.
      label: what the report shows, with its unit.
      kind: ``simulated`` (the MuJoCo humanoid) or ``kinematic`` (the sampled motion).
      better: ``lower``, ``higher`` or ``""`` (neither: e.g. contact frames, good or bad by scene).
      read: one sample's statistics -> the value, or None where the file does not hold it.
    """

    key: str
    label: str
    kind: str
    better: str
    read: Callable[[dict], float | None]


def _get(d: dict, *path: str) -> float | None:
    for k in path:
        if not isinstance(d, dict) or k not in d:
            return None
        d = d[k]
    return None if isinstance(d, bool) or not isinstance(d, int | float) else float(d)


def _fell(s: dict) -> float | None:
    f = _get(s, "tracking", "reactor", "fall_frame")
    return None if f is None else float(f >= 0)


HEADLINE: tuple[Metric, ...] = (
    Metric("reactor_tracking_error_mm", "reactor tracking error [mm]", "simulated", "lower",
           lambda s: _get(s, "tracking", "reactor", "tracking_error_mm", "mean")),
    Metric("reactor_fell", "reactor fell (samples)", "simulated", "lower", _fell),
    Metric("reactor_residual_force_share", "residual force on the reactor [share of body weight]", "simulated",
           "lower", lambda s: _get(s, "tracking", "reactor", "residual_force_share_of_weight", "mean")),
    Metric("inter_person_penetration_mm_sim", "inter-person penetration [mm]", "simulated", "lower",
           lambda s: _get(s, "simulated", "inter_person_penetration_mm", "mean")),
    Metric("inter_person_penetration_mm_kin", "inter-person penetration [mm]", "kinematic", "lower",
           lambda s: _get(s, "kinematic", "inter_person_penetration_mm", "mean")),
    Metric("reactor_foot_skating_mm_kin", "reactor foot skating [mm]", "kinematic", "lower",
           lambda s: _get(s, "kinematic", "reactor", "foot_skating_mm", "mean")),
    Metric("reactor_foot_skating_mm_sim", "reactor foot skating [mm]", "simulated", "lower",
           lambda s: _get(s, "simulated", "reactor", "foot_skating_mm", "mean")),
    Metric("reactor_ground_penetration_mm_kin", "reactor ground penetration [mm]", "kinematic", "lower",
           lambda s: _get(s, "kinematic", "reactor", "ground_penetration_mm", "mean")),
    Metric("reactor_floating_mm_kin", "reactor floating [mm]", "kinematic", "lower",
           lambda s: _get(s, "kinematic", "reactor", "floating_mm", "mean")),
    Metric("person_contact_frames", "frames with person-person contact", "simulated", "",
           lambda s: _get(s, "contacts", "person_contact_frames")),
    Metric("contact_recall_touch", "planned contact frames met by a MuJoCo contact [share]", "simulated", "higher",
           lambda s: _get(s, "contact_fidelity", "recall_touch")),
    Metric("contact_recall_near", "planned contact frames met within 1 cm [share]", "simulated", "higher",
           lambda s: _get(s, "contact_fidelity", "recall_near")),
    Metric("contact_precision_touch", "MuJoCo hand contacts the plan has [share]", "simulated", "higher",
           lambda s: _get(s, "contact_fidelity", "precision_touch")),
)
MPJPE = Metric("mpjpe_mm_vs_reference", "MPJPE against the reference reactor [mm]", "kinematic", "lower",
               lambda s: None)

# Per-sample keys of STATS.json left out of the full table: settings, timing, per-pair tables, frame lists.
_SKIP = {"config", "timing", "pairs", "frames", "fps", "persons", "mass_kg", "samples"}


@dataclasses.dataclass(frozen=True)
class Values:
    """One metric over the S samples of a run: ``per_sample`` (None where a sample lacks it)."""

    per_sample: tuple[float | None, ...]

    @property
    def known(self) -> np.ndarray:
        return np.array([v for v in self.per_sample if v is not None], np.float64)

    @property
    def mean(self) -> float | None:
        k = self.known
        return float(k.mean()) if k.size else None

    @property
    def sd(self) -> float | None:
        """Sample standard deviation (ddof 1); 0 for one value."""
        k = self.known
        return float(k.std(ddof=1)) if k.size > 1 else (0.0 if k.size else None)

    def as_json(self) -> dict[str, Any]:
        return {"per_sample": list(self.per_sample), "mean": self.mean, "sd": self.sd}


def sample_stats(stats: dict) -> list[dict]:
    """The statistics of every sample: STATS.json's ``samples`` (the whole file where it has none).

    Older files hold only ``tracking`` per sample; sample 0 then takes the rest from the file itself
    (sample 0 is the run that the file's top level describes).
    """
    samples = stats.get("samples")
    if not isinstance(samples, list) or not samples:
        return [stats]
    out = []
    for s, entry in enumerate(samples):
        full = entry if isinstance(entry, dict) and "tracking" in entry else {"tracking": entry}
        if s == 0:
            full = {**{k: v for k, v in stats.items() if k != "samples"}, **full}
        out.append(full)
    return out


def flatten(stats: dict) -> dict[str, float]:
    """Numeric scalars of one sample's statistics as ``a.b.c`` keys (settings and per-pair tables left out)."""
    out: dict[str, float] = {}

    def walk(prefix: str, d: Any) -> None:
        if isinstance(d, dict):
            for k, v in d.items():
                if k not in _SKIP:
                    walk(f"{prefix}.{k}" if prefix else str(k), v)
        elif isinstance(d, int | float) and not isinstance(d, bool):
            out[prefix] = float(d)

    walk("", stats)
    return out


def key_label(key: str) -> str:
    """A readable label of a flattened key: ``simulated.reactor.foot_skating_mm.mean`` ->
    ``simulated: reactor foot skating, mean [mm]``."""
    parts = key.split(".")
    head = parts[0] if parts[0] in ("kinematic", "simulated", "tracking", "contacts", "stability") else ""
    rest = parts[1:] if head else parts
    stat = rest.pop() if rest and rest[-1] in ("mean", "max") else ""
    units = {"_mm": "mm", "_n": "N", "_nm": "N m", "_kg": "kg", "_share_of_weight": "share of weight",
             "_share": "share"}
    unit = ""
    words = []
    for w in rest:
        for sfx, u in units.items():
            if w.endswith(sfx):
                w, unit = w[: -len(sfx)], u
                break
        words.append(w.replace("_", " "))
    text = " ".join(words) + (f", {stat}" if stat else "") + (f" [{unit}]" if unit else "")
    kind = {"tracking": "simulated", "stability": "simulated"}.get(head, head)
    return f"{kind}: {text}" if kind else text


def mpjpe_per_sample(scene: SimScene) -> tuple[float, ...] | None:
    """Mean per-joint position error [mm] of each sampled reactor against the reference reactor, or None."""
    ref = scene.clip.extras.get("reactor_reference")
    samples = scene.clip.reactor_samples
    if ref is None:
        return None
    if samples is None:
        samples = scene.clip.reactor[None]
    err = np.linalg.norm(samples.astype(np.float64) - np.asarray(ref, np.float64)[None], axis=-1)  # (S, N, J) [m]
    return tuple(float(1000.0 * e.mean()) for e in err)


def provenance(scene: SimScene) -> dict[str, Any]:
    """Checkpoint (name, hash), seed, samples, sampler and steps, guidance and its settings, versions:
    from the newest ``sample`` record of the file's history (and its ``track`` record)."""
    history = list(scene.clip.meta.get("history", []))
    sample = next((r for r in reversed(history) if r.get("verb") == "sample"), {})
    track = next((r for r in reversed(history) if r.get("verb") == "track"), {})
    out: dict[str, Any] = {k: sample[k] for k in ("checkpoint", "checkpoint_sha256", "seed", "samples", "sampler",
                                                 "steps", "guidance", "gamma", "contact_guidance", "eta",
                                                 "windows") if k in sample}
    if "checkpoint" in out:
        out["checkpoint"] = str(out["checkpoint"]).rstrip("/").rsplit("/", 1)[-1]
    out["versions"] = sample.get("versions") or {"remos-sim": sample.get("version") or track.get("version")}
    if track:
        out["tracking"] = {k: v for k, v in track.items() if k not in ("verb", "version", "stage")}
    return out


def flags(stats: list[dict], scene: SimScene) -> list[str]:
    """Falls, instabilities and planned contacts that did not happen, in words: ``sample 0: ...``, or
    ``samples 0, 1, 2: ...`` where several samples have the same flag."""
    found: dict[str, list[int]] = {}
    for line in _sample_flags(stats, scene):
        s, _, text = line.partition(": ")
        found.setdefault(text, []).append(int(s.split()[1]))
    return [f"sample{'s' if len(v) > 1 else ''} {', '.join(map(str, v))}: {t}" for t, v in found.items()]


def _sample_flags(stats: list[dict], scene: SimScene) -> list[str]:
    out = []
    fps = scene.fps
    planned = [c for c in scene.clip.meta.get("contacts", []) if isinstance(c, dict) and "start" in c]
    for s, st in enumerate(stats):
        for who in ("reactor", "actor"):
            f = _get(st, "tracking", who, "fall_frame")
            if f is not None and f >= 0:
                err = _get(st, "tracking", who, "tracking_error_mm", "mean")
                out.append(f"sample {s}: the {who} fell at frame {int(f)} ({f / fps:.2f} s)"
                           + (f"; its tracking error ({err:.1f} mm) measures the fall" if err is not None else ""))
        u = _get(st, "stability", "unstable_frame")
        if u is not None and u >= 0:
            out.append(f"sample {s}: the simulation went unstable at frame {int(u)} and was stopped there")
        hand_frames = (st.get("contacts", {}).get("hands") or {}).get("frames")
        if planned and hand_frames is not None:
            for c in planned[::2] if len(planned) > 1 and _mirrored(planned) else planned:
                hit = [f for f in hand_frames if c["start"] <= f < c["end"]]
                near = [f for f in (st.get("contacts", {}).get("hands") or {}).get("near_frames", [])
                        if c["start"] <= f < c["end"]]
                if not hit:
                    what = "only near hand contact (within 1 cm, no force)" if near else "no hand contact"
                    out.append(f"sample {s}: {what} during the planned {c.get('kind', 'contact')} of "
                               f"{c.get('hand')} and {c.get('other')} (frames {c['start']}-{c['end'] - 1})")
    return out


def _mirrored(planned: list[dict]) -> bool:
    """A hand-in-hand contact is listed once for each hand (docs/formats.md): report it once."""
    return all(a.get("hand") == b.get("other") and a.get("other") == b.get("hand")
               for a, b in zip(planned[::2], planned[1::2], strict=False))


@dataclasses.dataclass(frozen=True)
class RunSummary:
    """A run over its samples: headline values, every STATS number per sample, flags and provenance."""

    samples: int
    headline: dict[str, Values]
    full: dict[str, Values]
    flags: tuple[str, ...]
    provenance: dict[str, Any]

    def as_json(self) -> dict[str, Any]:
        metrics = {m.key: m for m in (*HEADLINE, MPJPE)}
        return {
            "samples": self.samples,
            "shown_sample": 0,  # the sample of the SIM file's contacts, the figures and the contact sheet
            "headline": {k: {"label": metrics[k].label, "kind": metrics[k].kind, "better": metrics[k].better,
                             **v.as_json()} for k, v in self.headline.items()},
            "flags": list(self.flags),
            "provenance": self.provenance,
        }


def summarize_run(scene: SimScene, stats: dict | None = None) -> RunSummary:
    """The :class:`RunSummary` of a tracked run (`stats`: its STATS.json, default ``scene.stats``)."""
    per = sample_stats(scene.stats if stats is None else stats)
    S = len(per)
    headline: dict[str, Values] = {}
    for m in HEADLINE:
        v = tuple(m.read(s) for s in per)
        if any(x is not None for x in v):
            headline[m.key] = Values(v)
    mp = mpjpe_per_sample(scene)
    if mp is not None:
        headline[MPJPE.key] = Values(mp)
    flat = [flatten(s) for s in per]
    keys = list(dict.fromkeys(k for f in flat for k in f))
    full = {k: Values(tuple(f.get(k) for f in flat)) for k in keys
            if not k.endswith(("fall_frame", "unstable_frame"))}
    return RunSummary(S, headline, full, tuple(flags(per, scene)), provenance(scene))


def metric(key: str) -> Metric:
    return next(m for m in (*HEADLINE, MPJPE) if m.key == key)


def compare(a: RunSummary, b: RunSummary, names: Sequence[str] = ("unguided", "guided")) -> tuple[
        dict[str, float], list[str]]:
    """(b - a per headline metric, notes in words where one run's best sample beats every sample of the
    other against the direction of the means)."""
    diff, notes = {}, []
    for k in [k for k in a.headline if k in b.headline]:  # in the headline's order
        va, vb = a.headline[k], b.headline[k]
        if va.mean is None or vb.mean is None:
            continue
        diff[k] = vb.mean - va.mean
        m = metric(k)
        if not m.better or (va.known.size < 2 and vb.known.size < 2):
            continue
        sign = 1.0 if m.better == "lower" else -1.0
        (wn, w), (ln, lo) = ((names[1], vb), (names[0], va)) if sign * diff[k] < 0 else ((names[0], va),
                                                                                         (names[1], vb))
        best = int(np.argmin([np.inf if x is None else sign * x for x in lo.per_sample]))
        bv = lo.per_sample[best]
        if bv is not None and all(x is None or sign * bv < sign * x for x in w.per_sample) and diff[k] != 0:
            notes.append(f"{m.label} ({m.kind}): {wn} is better on the mean, but {ln} sample {best} ({bv:.3g}) "
                         f"beats every {wn} sample")
    return diff, notes
