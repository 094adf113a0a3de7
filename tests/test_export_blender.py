"""Blender reads the exported scene: materials per person, the armature on SIM's joints, the frame range.

Blender runs as a Python module (``bpy`` from PyPI) in a virtual environment of its own, because its
wheels pin one CPython (bpy 5.0 is built for 3.11 only, later releases for 3.13) and bring their own
numpy. The venv is ``.venv-bpy`` in the repository (or ``$REMOS_BPY_VENV``); the fixture creates it
where it is missing (``pip install bpy``, about 400 MB) and skips with the reason where that fails.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("mujoco")
pytest.importorskip("pxr")

REPO = Path(__file__).resolve().parents[1]
PROBE = Path(__file__).with_name("blender_probe.py")
BPY_VENV = Path(os.environ.get("REMOS_BPY_VENV", REPO / ".venv-bpy"))


def _skip_or_fail(reason: str):
    if os.environ.get("CI") == "true":  # .ci/run installs bpy: a failure there is a failure
        pytest.fail(reason)
    pytest.skip(reason)


def _python311() -> str | None:
    if sys.version_info[:2] == (3, 11):
        return sys.executable
    return shutil.which("python3.11")


@pytest.fixture(scope="session")
def bpy_python() -> Path:
    py = BPY_VENV / "bin" / "python"
    if not py.exists():
        base = _python311()
        if base is None:
            _skip_or_fail("bpy from PyPI needs CPython 3.11 (bpy 5.0) and none was found; set REMOS_BPY_VENV "
                          "to a virtual environment with bpy")
        try:
            subprocess.run([base, "-m", "venv", str(BPY_VENV)], check=True, capture_output=True, timeout=300)
            subprocess.run([str(py), "-m", "pip", "install", "-q", "bpy"], check=True, capture_output=True,
                           timeout=1800)
        except (subprocess.CalledProcessError, subprocess.TimeoutExpired) as e:
            shutil.rmtree(BPY_VENV, ignore_errors=True)
            detail = (getattr(e, "stderr", b"") or b"").decode(errors="replace").strip().splitlines()[-1:]
            _skip_or_fail(f"cannot install bpy into {BPY_VENV} ({' '.join(detail) or e})")
    check = subprocess.run([str(py), "-c", "import bpy"], capture_output=True, timeout=300)
    if check.returncode != 0:
        _skip_or_fail(f"{py} cannot import bpy: {check.stderr.decode(errors='replace').strip()[-300:]}")
    return py


@pytest.fixture(scope="module")
def tracked_scene(tmp_path_factory, cli):
    """A short synthetic handshake, tracked in MuJoCo and exported: (SIM.npz, scene.usda)."""
    from remos_sim.motion.clip import save_pair
    from remos_sim.synth import SynthConfig, generate_clip

    d = tmp_path_factory.mktemp("blender")
    save_pair(generate_clip("handshake", 2_000_003, SynthConfig(seconds=3.0, fps=20.0)), d / "pair.npz")
    code, _, err = cli("track", d / "pair.npz", "-o", d / "SIM.npz", "--quiet")
    assert code == 0, err
    code, _, err = cli("export", d / "SIM.npz", "-o", d / "scene.usda", "--validate", "--quiet")
    assert code == 0, err
    return d / "SIM.npz", d / "scene.usda"


@pytest.fixture(scope="module")
def cli():  # module scope: the tracked scene is made once (tests/conftest.py's `cli` is per test)
    from remos_sim.cli import main

    def run(*argv):
        try:
            return main([str(a) for a in argv]), "", ""
        except SystemExit as e:
            return int(e.code or 0), "", ""

    return run


@pytest.mark.slow
def test_blender_imports_materials_armature_and_frame_range(bpy_python, tracked_scene, tmp_path):
    from pxr import Usd

    from remos_sim.export.usd import validate_stage
    from remos_sim.motion.clip import load_pair

    sim_path, usda = tracked_scene
    stage = Usd.Stage.Open(str(usda))
    assert validate_stage(stage) == []  # pxr.UsdValidation: every registered validator
    sim = load_pair(sim_path)
    N = sim.num_frames
    frames = [0, N // 2, N - 1]
    out = tmp_path / "blender.json"
    run = subprocess.run([str(bpy_python), str(PROBE), "--", str(usda), str(out), *map(str, frames)],
                         capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, run.stderr[-2000:]
    got = json.loads(out.read_text())
    assert got["result"] == ["FINISHED"]
    # the frame range: one time code per frame, 0 .. N-1
    assert (got["frame_start"], got["frame_end"]) == (0, N - 1)
    # each person's meshes carry that person's material (the ghost its translucent one)
    persons = {}
    for m in got["meshes"]:
        if m["person"]:
            want = m["person"] + ("_ghost" if m["part"] == "Ghost" else "")
            assert m["materials"] == [want], m
            persons[m["person"]] = persons.get(m["person"], 0) + 1
    assert persons.get("actor", 0) > 10 and persons.get("reactor", 0) > 10
    # one armature per person, its joints on SIM's simulated joints within 1 cm
    arms = {a["person"]: a for a in got["armatures"]}
    assert set(arms) == {"actor", "reactor"}
    names = sim.skeleton.joint_names
    for person, arm in arms.items():
        joints = sim.extras[f"{person}_sim"]
        for f in frames:
            heads = arm["heads"][str(f)]
            assert set(heads) == set(names)
            pos = np.array([heads[n] for n in names])
            err = np.linalg.norm(pos - joints[f], axis=-1)
            assert err.max() < 0.01, (person, f, names[int(err.argmax())], err.max())
