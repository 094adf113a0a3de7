"""Preview rendering: an MP4 at the clip's rate, a contact sheet, the paper's colours, lit contacts."""

from __future__ import annotations

import dataclasses
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("mujoco")
imageio_ffmpeg = pytest.importorskip("imageio_ffmpeg")

from remos_sim.export.demo_scene import write_demo_sim  # noqa: E402
from remos_sim.export.render import (  # noqa: E402
    RenderConfig,
    RenderUnavailableError,
    _camera_track,
    contact_kinds,
    contact_sheet,
    egl_context,
    key_frames,
    render_frames,
)
from remos_sim.export.simdata import Contacts, load_sim  # noqa: E402

SMALL = RenderConfig(width=320, height=184)


@pytest.fixture(scope="module")
def egl():
    """Skips where this machine has no EGL, except under CI (where .ci/run installs it)."""
    try:
        egl_context(16, 16).free()
    except RenderUnavailableError as e:
        if os.environ.get("CI") == "true":
            pytest.fail(f"CI=true but no EGL: {e}")
        pytest.skip(str(e))


@pytest.fixture(scope="module")
def sim_path(tmp_path_factory) -> Path:
    return write_demo_sim(tmp_path_factory.mktemp("render") / "SIM.npz", num_frames=20, fps=20.0)


def test_cli_render_writes_video_at_clip_rate_and_a_sheet(egl, cli, sim_path, tmp_path):
    out = tmp_path / "preview.mp4"
    code, stdout, err = cli("render", sim_path, "-o", out, "--width", "320", "--height", "184", "--ghost",
                            "--sheet-frames", "6")
    assert code == 0, err
    reader = imageio_ffmpeg.read_frames(str(out))
    meta = reader.__next__()
    frames = [np.frombuffer(f, np.uint8).reshape(184, 320, 3) for f in reader]
    assert meta["fps"] == pytest.approx(20.0) and meta["size"] == (320, 184)
    assert len(frames) == 20
    sheet = (tmp_path / "preview.png")
    import matplotlib.image

    img = matplotlib.image.imread(sheet)
    # 6 key frames, 4 per row, 4 px gaps, under a 90 px band with the title and the legend
    assert img.shape[:2] == (2 * 184 + 4 + 90, 4 * 320 + 3 * 4)
    assert "frames/s" in stdout


def test_frames_show_red_actor_and_blue_reactor(egl, sim_path):
    scene = load_sim(sim_path)
    _, img = next(iter(render_frames(scene, config=SMALL, frames=[5])))
    r, g, b = (img[..., k].astype(int) for k in range(3))
    red = (r > 120) & (r > 2 * b) & (r > 2 * g)
    blue = (b > 120) & (b > 2 * r)
    assert red.sum() > 300 and blue.sum() > 300
    # The actor stands left of the reactor in this camera (it looks across the line between them).
    assert np.argwhere(red)[:, 1].mean() < np.argwhere(blue)[:, 1].mean()


def test_contacts_are_highlighted(egl, sim_path):
    scene = load_sim(sim_path)
    frame = int(scene.contacts.frame[scene.contacts.part2 != "ground"][0])  # a person-person contact lights up
    bare = dataclasses.replace(scene, contacts=Contacts.empty())
    _, with_c = next(iter(render_frames(scene, config=SMALL, frames=[frame])))
    _, without = next(iter(render_frames(bare, config=SMALL, frames=[frame])))

    def yellow(img):
        r, g, b = (img[..., k].astype(int) for k in range(3))
        return ((r > 150) & (g > 120) & (b < 90)).sum()

    assert yellow(with_c) > yellow(without) + 20


def test_key_frames_and_sheet_layout():
    assert key_frames(20, 4) == [0, 6, 13, 19]
    assert key_frames(3, 8) == [0, 1, 2]
    tiles = [np.full((8, 16, 3), k, np.uint8) for k in range(5)]
    sheet = contact_sheet(tiles, 2)
    assert sheet.shape == (3 * 8 + 2 * 4, 2 * 16 + 4, 3)
    assert sheet[0, 0, 0] == 0 and sheet[12, 20, 0] == 3 and sheet[-1, -1, 0] == 255


def test_bad_config_is_an_error(cli, sim_path, tmp_path):
    code, _, err = cli("render", sim_path, "-o", tmp_path / "p.mp4", "--width", "333")
    assert code == 2 and err.startswith("error:") and "multiple of 8" in err
    assert not (tmp_path / "p.mp4").exists()
    code, _, err = cli("render", sim_path, "-o", tmp_path / "p.avi")
    assert code == 2 and ".mp4" in err


def test_without_egl_render_says_so_in_one_line(sim_path, tmp_path):
    """Where EGL cannot be used (here: PyOpenGL pinned to another platform) -> one error line, exit 2."""
    env = dict(os.environ, PYOPENGL_PLATFORM="glx", MUJOCO_GL="egl")
    out = tmp_path / "p.mp4"
    proc = subprocess.run([sys.executable, "-m", "remos_sim.cli", "render", str(sim_path), "-o", str(out)],
                          env=env, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error:") and "libegl1" in lines[0]
    assert not out.exists() and not out.with_suffix(".png").exists()


def test_ghost_draws_the_kinematic_target(egl, sim_path):
    scene = load_sim(sim_path)
    _, plain = next(iter(render_frames(scene, config=SMALL, frames=[10])))
    _, ghost = next(iter(render_frames(scene, config=dataclasses.replace(SMALL, ghost=True), frames=[10])))
    assert (np.abs(plain.astype(int) - ghost).sum(-1) > 30).sum() > 100


def test_contacts_are_told_apart_person_near_ground(sim_path, tmp_path):
    """Near contacts are the file's contact_near where it has one, else those of negative depth."""
    scene = load_sim(sim_path)
    c = scene.contacts
    kinds = contact_kinds(scene)
    ground = (c.part1 == "ground") | (c.part2 == "ground")
    assert (kinds[ground] == "ground").all() and (kinds[~ground & (c.depth < 0)] == "near").all()
    assert (kinds[~ground & (c.depth >= 0)] == "person").all()
    with np.load(sim_path) as z:
        arrays = dict(z)
    near = np.zeros(len(arrays["contact_frame"]), bool)
    near[0] = True
    np.savez(tmp_path / "SIM.npz", **arrays, contact_near=near)
    s2 = load_sim(tmp_path / "SIM.npz")
    order = np.argsort(arrays["contact_frame"], kind="stable")
    want = np.where(np.isin(s2.contacts.part1, ["ground"]) | np.isin(s2.contacts.part2, ["ground"]), "ground",
                    np.where(near[order], "near", "person"))
    assert (contact_kinds(s2) == want).all()


def test_camera_looks_across_the_line_between_the_persons(sim_path):
    """The view direction is perpendicular to actor -> reactor, so the gap between them shows."""
    scene = load_sim(sim_path)
    from remos_sim.export.simdata import body_poses

    _, _, azimuth = _camera_track(scene, -15.0)
    xpos, _ = body_poses(scene.model, scene.qpos)
    person = np.asarray(scene.body_person)
    line = (xpos[:, person == "reactor"].mean(1) - xpos[:, person == "actor"].mean(1)).mean(0)[:2]
    view = np.array([np.cos(np.radians(azimuth)), np.sin(np.radians(azimuth))])
    assert abs(view @ line) / np.linalg.norm(line) < 0.05
