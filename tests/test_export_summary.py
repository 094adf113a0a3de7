"""A run summarized over all its samples: per-sample values, mean and sd, flags in words, the comparison."""

from __future__ import annotations

import json

import numpy as np
import pytest

pytest.importorskip("mujoco")
matplotlib = pytest.importorskip("matplotlib")
matplotlib.use("Agg")

from remos_sim.export.demo_scene import write_demo_sim  # noqa: E402
from remos_sim.export.report import write_report  # noqa: E402
from remos_sim.export.simdata import load_sim  # noqa: E402
from remos_sim.export.summary import compare, key_label, summarize_run  # noqa: E402


def _sample(err: float, fall: int = -1, hand_frames=(3, 4), pen: float = 1.0) -> dict:
    return {
        "tracking": {"reactor": {"tracking_error_mm": {"mean": err, "max": 2 * err}, "fall_frame": fall,
                                 "residual_force_share_of_weight": {"mean": 0.05, "max": 0.1}},
                     "actor": {"tracking_error_mm": {"mean": 5.0, "max": 9.0}, "fall_frame": -1}},
        "kinematic": {"inter_person_penetration_mm": {"mean": pen, "max": pen}},
        "simulated": {"inter_person_penetration_mm": {"mean": pen / 2, "max": pen}},
        "contacts": {"person_contact_frames": len(hand_frames), "hands": {"frames": list(hand_frames)}},
        "stability": {"unstable_frame": -1},
    }


UNGUIDED = [_sample(668.9, fall=22), _sample(27.7), _sample(9.8)]
GUIDED = [_sample(13.9, hand_frames=()), _sample(18.6), _sample(13.3)]


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    d = tmp_path_factory.mktemp("run3")
    for name, samples in (("unguided", UNGUIDED), ("guided", GUIDED)):
        write_demo_sim(d / name / "SIM.npz", num_frames=24, fps=24.0)
        (d / name / "STATS.json").write_text(json.dumps({**samples[0], "samples": samples}))
    return d


def test_every_sample_its_mean_and_sd(run_dir):
    s = summarize_run(load_sim(run_dir / "unguided" / "SIM.npz"))
    v = s.headline["reactor_tracking_error_mm"]
    assert s.samples == 3 and v.per_sample == (668.9, 27.7, 9.8)
    assert v.mean == pytest.approx(np.mean([668.9, 27.7, 9.8]))
    assert v.sd == pytest.approx(np.std([668.9, 27.7, 9.8], ddof=1))
    assert s.headline["reactor_fell"].per_sample == (1.0, 0.0, 0.0)
    assert s.full["tracking.actor.tracking_error_mm.max"].per_sample == (9.0, 9.0, 9.0)
    assert any("sample 0: the reactor fell at frame 22" in f for f in s.flags)
    assert s.provenance["seed"] == 7 and s.provenance["sampler"] == "ddim"


def test_comparison_says_where_a_worse_run_has_the_best_sample(run_dir):
    a = summarize_run(load_sim(run_dir / "unguided" / "SIM.npz"))
    b = summarize_run(load_sim(run_dir / "guided" / "SIM.npz"))
    diff, notes = compare(a, b)
    assert diff["reactor_tracking_error_mm"] == pytest.approx(np.mean([13.9, 18.6, 13.3]) - np.mean([668.9, 27.7, 9.8]))
    assert any("unguided sample 2 (9.8) beats every guided sample" in n for n in notes)


def test_planned_contact_that_did_not_happen_is_flagged(run_dir, tmp_path):
    sim = load_sim(run_dir / "guided" / "SIM.npz")
    clip = sim.clip.replace(meta={**sim.clip.meta, "contacts": [
        {"hand": "actor:right_hand", "other": "reactor:right_hand", "start": 2, "end": 6, "kind": "grasp"},
        {"hand": "reactor:right_hand", "other": "actor:right_hand", "start": 2, "end": 6, "kind": "grasp"}]})
    import dataclasses

    s = summarize_run(dataclasses.replace(sim, clip=clip))
    missing = [f for f in s.flags if "no hand contact during the planned grasp" in f]
    assert len(missing) == 1 and missing[0].startswith("sample 0:")  # listed once for the two hands


def test_report_holds_every_sample_and_the_mean(run_dir, tmp_path):
    rep = write_report(run_dir, output=tmp_path / "r.md")
    text = rep.path.read_text()
    assert "| reactor tracking error [mm] | simulated | 669, 27.7, 9.80 | 13.9, 18.6, 13.3 |" in text
    assert "| reactor tracking error [mm] | simulated | ↓ | 235 ± 375 | 15.3 ± 2.90 | -220 (better) |" in text
    assert "| reactor fell (samples) | simulated | ↓ | 1 of 3 | 0 of 3 |" in text
    assert "unguided sample 0: the reactor fell at frame 22 (0.92 s)" in text
    assert "Provenance" in text and "| seed | 7 | 7 |" in text
    assert (tmp_path / "r_figures" / "series.png").is_file()


def test_html_report_is_self_contained(run_dir, tmp_path):
    import re

    rep = write_report(run_dir, output=tmp_path / "r.html")
    html = rep.path.read_text()
    srcs = re.findall(r'src="([^"]*)"', html)
    assert srcs and all(s.startswith("data:image/png;base64,") for s in srcs)
    assert list(tmp_path.iterdir()) == [rep.path]  # no figures folder beside it
    # the same folder takes a Markdown report too: their figures do not collide
    write_report(run_dir, output=tmp_path / "r.md")


def test_labels_are_words_with_units():
    assert key_label("simulated.reactor.foot_skating_mm.mean") == "simulated: reactor foot skating, mean [mm]"
    assert key_label("tracking.reactor.residual_force_share_of_weight.max") == (
        "simulated: reactor residual force, max [share of weight]")
