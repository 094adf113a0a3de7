"""The report: figures whose plotted data are the run's contacts, penetration and tracking error."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("mujoco")
matplotlib = pytest.importorskip("matplotlib")
matplotlib.use("Agg")

from remos_sim.export.demo_scene import write_demo_sim  # noqa: E402
from remos_sim.export.plots import contact_timeline, frame_series, plot_series  # noqa: E402
from remos_sim.export.report import find_runs, write_report  # noqa: E402
from remos_sim.export.simdata import load_sim  # noqa: E402

STATS = {"tracking": {"actor": {"tracking_error_mm": {"mean": 12.5, "max": 30.0}, "tracked_share": 1.0}},
         "contacts": {"person_contact_share": 0.4, "pairs": {"a|b": {"frames": 3}}}, "config": {"kp_scale": 1.0}}


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory) -> Path:
    d = tmp_path_factory.mktemp("run")
    write_demo_sim(d / "guided" / "SIM.npz", num_frames=24, fps=24.0)
    write_demo_sim(d / "unguided" / "SIM.npz", num_frames=24, fps=24.0, with_target=False)
    (d / "guided" / "STATS.json").write_text(json.dumps(STATS))
    return d


def test_runs_are_found_and_ordered(run_dir, tmp_path):
    assert list(find_runs(run_dir)) == ["unguided", "guided"]
    (tmp_path / "x.npz").write_bytes(b"")
    with pytest.raises(Exception, match="no tracked scene"):
        find_runs(tmp_path)


def test_report_figures_hold_the_run_data(run_dir, tmp_path):
    rep = write_report(run_dir, output=tmp_path / "r.md")
    scene = load_sim(run_dir / "guided" / "SIM.npz")
    c = scene.contacts
    # Contact timeline: each pair's active frames are exactly the frames of its recorded contacts.
    tl = rep.timelines["guided"]
    assert set(tl.pairs) == set(np.char.add(np.char.add(c.part1, "|"), c.part2).tolist())
    for r, pair in enumerate(tl.pairs):
        a, b = pair.split("|")
        sel = (c.part1 == a) & (c.part2 == b)
        assert set(np.flatnonzero(tl.active[r])) == set(c.frame[sel].tolist())
        np.testing.assert_allclose(tl.force[r].sum(), c.force[sel].sum(), rtol=1e-6)
    # Tracking error: the mean joint distance of the simulation to the target, from the raw arrays.
    s = rep.series["guided"]
    with np.load(run_dir / "guided" / "SIM.npz") as z:
        ref = np.linalg.norm(z["actor_sim"].astype(np.float64) - z["actor"], axis=-1).mean(-1) * 1000
        person = z["contact_part2"] != "ground"
        deepest = np.zeros(24)
        for f, d in zip(z["contact_frame"][person], z["contact_depth"][person], strict=True):
            deepest[f] = max(deepest[f], d * 1000)
    np.testing.assert_allclose(s.tracking_error_mm["actor"], ref, rtol=1e-6)
    np.testing.assert_allclose(s.person_penetration_mm, deepest, rtol=1e-5)
    assert s.person_penetration_mm.max() > 0 and s.tracking_error_mm["actor"].min() > 0
    # The figure's lines are those numbers (read back from matplotlib).
    fig = plot_series(rep.series)
    lines = {ln.get_label(): ln for ax in fig.axes for ln in ax.get_lines()}
    np.testing.assert_allclose(lines["guided: actor"].get_ydata(), ref, rtol=1e-6)
    np.testing.assert_allclose(lines["guided: person-person"].get_ydata(), deepest, rtol=1e-5)
    np.testing.assert_allclose(lines["unguided: reactor"].get_xdata(), np.arange(24) / 24.0)
    # The tables: STATS.json numbers as given (labelled in words), the SIM summaries, a column per run.
    text = rep.path.read_text()
    assert "| metric | unguided | guided |" in text
    assert "| simulated: actor tracking error, mean [mm] | - | 12.5 | - | 12.5 |" in text
    assert "| contacts: person contact [share] | - | 0.400 | - | 0.400 |" in text and "a|b" not in text
    assert rep.metrics["guided"]["simulated: actor tracking error, mean [mm]"] == pytest.approx(ref.mean())
    for p in rep.figures.values():
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and os.path.relpath(p, tmp_path) in text


def test_cli_report_html_and_errors(cli, run_dir, tmp_path):
    code, out, err = cli("report", run_dir, "-o", tmp_path / "r.html")
    assert code == 0, err
    html = (tmp_path / "r.html").read_text()
    assert html.startswith("<!doctype html>") and "<th>guided</th>" in html and 'src="data:image/png;base64,' in html
    code, _, err = cli("report", run_dir, "-o", tmp_path / "r.html")
    assert code == 2 and "--overwrite" in err
    code, _, err = cli("report", tmp_path / "nothing")
    assert code == 2 and err.startswith("error:") and err.count("\n") == 1
    code, _, err = cli("report", run_dir, "-o", tmp_path / "r.pdf")
    assert code == 2 and ".md or .html" in err


@pytest.mark.slow
def test_real_track_output_exports_renders_and_reports(cli, cmu_pair, tmp_path):
    """The CMU pair through convert -> track, then export, report (and render where EGL exists)."""
    from pxr import Usd

    from remos_sim.export.simdata import geom_poses
    from remos_sim.export.usd import validate_stage
    from remos_sim.motion.clip import load_pair, save_pair

    code, _, err = cli("convert", *cmu_pair, "-o", tmp_path / "pair.npz", "--fps", "30")
    assert code == 0, err
    clip = load_pair(tmp_path / "pair.npz")
    save_pair(clip.replace(actor=clip.actor[:30], reactor=clip.reactor[:30]), tmp_path / "short.npz")
    run = tmp_path / "run" / "unguided"
    run.mkdir(parents=True)
    code, _, err = cli("track", tmp_path / "short.npz", "-o", run / "SIM.npz", "--stats", run / "STATS.json")
    assert code == 0, err
    code, _, err = cli("export", run / "SIM.npz", "-o", tmp_path / "scene.usdc", "--validate")
    assert code == 0, err
    stage = Usd.Stage.Open(str(tmp_path / "scene.usdc"))
    assert validate_stage(stage) == []
    scene = load_sim(run / "SIM.npz")
    xpos, _ = geom_poses(scene.model, scene.qpos)
    import mujoco
    from pxr import UsdGeom

    ids = {mujoco.mj_id2name(scene.model, mujoco.mjtObj.mjOBJ_GEOM, g): g for g in range(scene.model.ngeom)}
    cache, checked = UsdGeom.XformCache(), 0
    for prim in Usd.PrimRange(stage.GetPrimAtPath("/World/Reactor/Sim")):
        name = prim.GetCustomDataByKey("mujoco:geom")
        if name:
            for t in (0, 29):
                cache.SetTime(Usd.TimeCode(t))
                m = np.array(cache.GetLocalToWorldTransform(prim))
                np.testing.assert_allclose(m[3, :3], xpos[t, ids[name]], atol=1e-5)
                checked += 1
    assert checked > 20
    rep = write_report(tmp_path / "run")
    stats = json.loads((run / "STATS.json").read_text())
    for p in ("actor", "reactor"):  # the plotted tracking error is the one track reports
        assert rep.series["unguided"].tracking_error_mm[p].mean() == pytest.approx(
            stats["tracking"][p]["tracking_error_mm"]["mean"], rel=1e-4)
    for pair, summary in stats["contacts"]["pairs"].items():
        r = rep.timelines["unguided"].pairs.index(pair)
        assert rep.timelines["unguided"].active[r].sum() == summary["frames"]
    from remos_sim.export.render import RenderUnavailableError, egl_context

    try:
        egl_context(16, 16).free()
        has_egl = True
    except RenderUnavailableError:
        has_egl = os.environ.get("CI") == "true"  # CI installs EGL: there the render below must work
    if has_egl:
        code, _, err = cli("render", run / "SIM.npz", "-o", tmp_path / "p.mp4", "--quiet")
        assert code == 0, err
        assert (tmp_path / "p.mp4").stat().st_size > 1000 and (tmp_path / "p.png").exists()
    assert contact_timeline(scene).active.shape[1] == 30 and frame_series(scene).time.shape == (30,)
