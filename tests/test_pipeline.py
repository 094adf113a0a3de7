"""The whole pipeline: scene files are checked, a tiny scene and the real CMU actor run end to end."""

import json
import os
from pathlib import Path

import numpy as np
import pytest

from remos_sim.errors import InputError
from remos_sim.nn.checkpoint import SHIPPED_CHECKPOINT
from remos_sim.scene import load_scene

REPO = Path(__file__).resolve().parents[1]
# Developers may point the end-to-end runs at another checkpoint; CI uses the shipped one.
CHECKPOINT = os.environ.get("REMOS_TEST_CHECKPOINT", str(SHIPPED_CHECKPOINT))


def _scene(tmp_path, text, name="s.toml"):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_shipped_scenes_load():
    names = {load_scene(p).name for p in sorted((REPO / "scenes").glob("*.toml"))}
    assert {"handshake", "dance", "spar", "push", "cmu_handshake"} <= names


@pytest.mark.parametrize(
    "text, message",
    [
        ("[actor]\nfamliy = 'handshake'\n", "unknown key \\[actor\\].famliy; known keys: .*family"),
        ("[sample]\nsteps = 'ten'\n", "\\[sample\\].steps must be int, got str 'ten'"),
        ("[sample]\nsampler = 'euler'\n", "must be one of ddpm, ddim"),
        ("[actor]\nfile = 'missing.npz'\n", "actor.file names 'missing.npz', which does not exist"),
        ("[sample]\nsamples = 0\n", "sample.samples must be >= 1"),
        ("[actor\n", "not valid TOML"),
        ("bogus = 1\n", "unknown key scene.bogus"),
    ],
)
def test_bad_scene_files_are_one_error_line(tmp_path, cli, text, message):
    p = _scene(tmp_path, text)
    with pytest.raises(InputError, match=message):
        load_scene(p)
    code, out, err = cli("run", p, "-o", tmp_path / "out")
    assert code == 2 and err.startswith("error:") and err.count("\n") == 1 and "Traceback" not in err
    assert not (tmp_path / "out").exists()


def _check_run(out: Path) -> dict:
    summary = json.loads((out / "summary.json").read_text())
    for f in ("actor.npz", "unguided/SIM.npz", "unguided/STATS.json", "guided/SIM.npz", "scene.usda", "report.md"):
        assert (out / f).is_file(), f
    assert set(summary["runs"]) == {"unguided", "guided"}
    for label, run in summary["runs"].items():
        stats = json.loads((out / label / "STATS.json").read_text())
        err = run["headline"]["reactor_tracking_error_mm"]
        # every sample, as track measured it, and their mean
        want = [s["tracking"]["reactor"]["tracking_error_mm"]["mean"] for s in stats["samples"]]
        assert err["per_sample"] == pytest.approx(want) and len(want) == run["samples"]
        assert err["mean"] == pytest.approx(sum(want) / len(want)) and err["kind"] == "simulated"
        assert run["provenance"]["checkpoint_sha256"] and run["provenance"]["versions"]["mujoco"]
    assert set(summary["guided_minus_unguided"]) <= set(summary["runs"]["guided"]["headline"])
    return summary


@pytest.mark.slow
def test_tiny_scene_end_to_end_and_resume(tmp_path, cli):
    scene = _scene(tmp_path, f"""
[actor]
family = "handshake"
seed = 2000001
seconds = 3.0
[sample]
checkpoint = "{CHECKPOINT}"
samples = 3
steps = 5
[guided]
steps = 5
[export]
render = false
""")
    out = tmp_path / "run"
    code, stdout, err = cli("run", scene, "-o", out)
    assert code == 0, err
    summary = _check_run(out)
    mpjpe = summary["runs"]["unguided"]["headline"]["mpjpe_mm_vs_reference"]  # a synthetic actor has a reference
    assert len(mpjpe["per_sample"]) == 3 and mpjpe["kind"] == "kinematic"
    report = (out / "report.md").read_text()  # the report holds every sample and the mean
    err = summary["runs"]["guided"]["headline"]["reactor_tracking_error_mm"]
    from remos_sim.export.report import _fmt

    assert ", ".join(_fmt(v) for v in err["per_sample"]) in report and _fmt(err["mean"]) in report
    # a second run reuses every stage and leaves the files as they were
    before = (out / "guided" / "SIM.npz").read_bytes()
    code, stdout, err = cli("run", scene, "-o", out)
    assert code == 0, err
    assert stdout.count("reused") == 7
    assert (out / "guided" / "SIM.npz").read_bytes() == before
    # the same folder refuses a different scene
    other = _scene(tmp_path, scene.read_text().replace("seed = 2000001", "seed = 2000002"), "other.toml")
    code, _, err = cli("run", other, "-o", out)
    assert code == 2 and "different scene" in err


def test_real_cmu_actor_end_to_end(tmp_path, cli, cmu_pair):
    scene = _scene(tmp_path, f"""
[actor]
file = "{cmu_pair[0]}"
[sample]
checkpoint = "{CHECKPOINT}"
samples = 1
steps = 5
[guided]
steps = 5
[export]
render = false
""")
    code, _, err = cli("run", scene, "-o", tmp_path / "cmu")
    assert code == 0, err
    summary = _check_run(tmp_path / "cmu")
    assert "mpjpe_mm_vs_reference" not in summary["runs"]["guided"]["headline"]  # the actor file has no reactor


def test_cmu_scene_takes_its_files_from_remos_cmu_dir(tmp_path, cli, monkeypatch):
    """The shipped CMU scene names no path outside the repository: its BVH comes from $REMOS_CMU_DIR, and a
    run without it (or with a folder that lacks the file) is one error line that says so, writing nothing."""
    path = REPO / "scenes" / "cmu_handshake.toml"
    assert "${REMOS_CMU_DIR}" in path.read_text() and "mocap.cs.cmu.edu" in path.read_text()
    monkeypatch.delenv("REMOS_CMU_DIR", raising=False)
    assert load_scene(path).actor.file == "${REMOS_CMU_DIR}/18_01.bvh"  # it loads without the data
    code, _, err = cli("run", path, "-o", tmp_path / "a")
    assert code == 2 and err.startswith("error:") and err.count("\n") == 1 and "Traceback" not in err, err
    assert "REMOS_CMU_DIR" in err and "not set" in err and "18_01.bvh" in err
    monkeypatch.setenv("REMOS_CMU_DIR", str(tmp_path / "empty"))
    code, _, err = cli("run", path, "-o", tmp_path / "b")
    assert code == 2 and err.count("\n") == 1 and f"({tmp_path / 'empty' / '18_01.bvh'}), which does not exist" in err
    assert not (tmp_path / "a").exists() and not (tmp_path / "b").exists()
    (tmp_path / "cmu").mkdir()
    (tmp_path / "cmu" / "18_01.bvh").write_text("HIERARCHY\n")
    monkeypatch.setenv("REMOS_CMU_DIR", str(tmp_path / "cmu"))
    scene = load_scene(path)
    assert scene.resolve(scene.actor.file) == tmp_path / "cmu" / "18_01.bvh"
    # a relative folder in the variable is the shell's: taken from the current directory, not the scene's
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("REMOS_CMU_DIR", "cmu")
    assert scene.resolve(scene.actor.file) == tmp_path / "cmu" / "18_01.bvh"


def test_shipped_scenes_name_no_path_outside_the_repository():
    for p in sorted((REPO / "scenes").glob("*.toml")):
        scene = load_scene(p)
        for f in (scene.actor.file, scene.sample.checkpoint):
            assert not f.startswith(("/", "..", "~")), (p.name, f)


def test_a_scene_actor_takes_its_synthetic_setup():
    """A scene's synthetic actor is drawn with its `setup` (default v4, the shipped model's data)."""
    from remos_sim.pipeline import load_actor
    from remos_sim.scene import ActorSpec, Scene
    from remos_sim.synth import SynthConfig, generate_clip

    for setup in ("v4", "real"):
        spec = ActorSpec(family="handshake", seed=2_000_001, setup=setup) if setup != "v4" else ActorSpec(
            family="handshake", seed=2_000_001)
        got = load_actor(Scene(actor=spec))
        want = generate_clip("handshake", 2_000_001, SynthConfig(seconds=4.0, fps=20.0, setup=setup))
        np.testing.assert_array_equal(got.actor, want.actor)
