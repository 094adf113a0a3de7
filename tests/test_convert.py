"""`remos-sim convert` and `convert_bvh`: the CMU pair, a generic centimetre BVH, bad input."""

from __future__ import annotations

import json

import numpy as np
import pytest

from remos_sim.errors import InputError
from remos_sim.motion.bvh import read_bvh
from remos_sim.motion.clip import load_pair
from remos_sim.motion.convert import ConvertConfig, convert_bvh, is_tpose_frame
from remos_sim.skeleton import SMPLH22

# A person 175 cm tall, Y up, facing +Z, joints named unlike CMU, rotation order Y X Z.
_LIMBS = {
    "Pelvis": (None, (0, 0, 0)), "Torso": ("Pelvis", (0, 12, 0)), "Chest": ("Torso", (0, 22, 0)),
    "NeckJ": ("Chest", (0, 18, 0)), "Skull": ("NeckJ", (0, 10, 0)),
    "L_Clavicle": ("Chest", (4, 15, 0)), "L_UpperArm": ("L_Clavicle", (14, 0, 0)),
    "L_Elbow": ("L_UpperArm", (28, 0, 0)), "L_Wrist": ("L_Elbow", (25, 0, 0)),
    "R_Clavicle": ("Chest", (-4, 15, 0)), "R_UpperArm": ("R_Clavicle", (-14, 0, 0)),
    "R_Elbow": ("R_UpperArm", (-28, 0, 0)), "R_Wrist": ("R_Elbow", (-25, 0, 0)),
    "L_Thigh": ("Pelvis", (9, -5, 0)), "L_Knee": ("L_Thigh", (0, -42, 0)), "L_Ankle": ("L_Knee", (0, -42, 0)),
    "L_Toe": ("L_Ankle", (0, -6, 12)),
    "R_Thigh": ("Pelvis", (-9, -5, 0)), "R_Knee": ("R_Thigh", (0, -42, 0)), "R_Ankle": ("R_Knee", (0, -42, 0)),
    "R_Toe": ("R_Ankle", (0, -6, 12)),
}  # fmt: skip
_END_SITES = {"Skull": (0, 18, 0), "L_Wrist": (8, 0, 0), "R_Wrist": (-8, 0, 0), "L_Toe": (0, 0, 4), "R_Toe": (0, 0, 4)}
_ORDER = "Yrotation Xrotation Zrotation"


def _cm_bvh_text(frames: int = 40, frame_time: float = 1 / 30, seed: int = 0) -> str:
    names = list(_LIMBS)
    children = {n: [c for c in names if _LIMBS[c][0] == n] for n in names}
    out = ["HIERARCHY"]
    dfs: list[str] = []

    def joint(n: str, depth: int) -> None:
        ind = "  " * depth
        dfs.append(n)
        out.append(f"{ind}{'ROOT' if depth == 0 else 'JOINT'} {n}")
        out.append(f"{ind}{{")
        out.append(f"{ind}  OFFSET {' '.join(map(str, _LIMBS[n][1]))}")
        chans = f"6 Xposition Yposition Zposition {_ORDER}" if depth == 0 else f"3 {_ORDER}"
        out.append(f"{ind}  CHANNELS {chans}")
        for c in children[n]:
            joint(c, depth + 1)
        if n in _END_SITES:
            out.extend(
                [f"{ind}  End Site", f"{ind}  {{", f"{ind}    OFFSET {' '.join(map(str, _END_SITES[n]))}", f"{ind}  }}"]
            )
        out.append(f"{ind}}}")

    joint("Pelvis", 0)
    rng = np.random.default_rng(seed)
    t = np.arange(frames) * frame_time
    phase = rng.uniform(0, 2 * np.pi, (len(dfs), 3))
    amp = rng.uniform(2, 15, (len(dfs), 3))
    rot = amp * np.sin(2 * np.pi * 1.2 * t[:, None, None] + phase)  # (N, J, 3) degrees, smooth
    root = np.stack([5 * np.sin(t), 96 + 2 * np.cos(3 * t), 100 * t], axis=1)  # walks +Z at 1 m/s
    out += ["MOTION", f"Frames: {frames}", f"Frame Time: {frame_time:.8f}"]
    for n in range(frames):
        out.append(" ".join(f"{x:.5f}" for x in np.concatenate([root[n], rot[n].ravel()])))
    return "\n".join(out) + "\n"


@pytest.fixture
def cm_bvh(tmp_path):
    path = tmp_path / "dancer.bvh"
    path.write_text(_cm_bvh_text())
    return path


def _one_error_line(err: str) -> None:
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error:"), err
    assert "Traceback" not in err


# The real CMU pair --------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def cmu_clip_path(cmu_pair, tmp_path_factory):
    from remos_sim.cli import main

    out = tmp_path_factory.mktemp("cmu") / "pair.npz"
    assert main(["convert", str(cmu_pair[0]), str(cmu_pair[1]), "-o", str(out), "--fps", "20", "--quiet"]) == 0
    return out


def test_cmu_pair_file_layout(cmu_clip_path):
    clip = load_pair(cmu_clip_path)
    # 303 captured frames at 120 fps (2.52 s) -> 51 frames at 20 fps.
    assert clip.fps == 20.0 and clip.num_frames == 51
    assert clip.skeleton is SMPLH22 or clip.skeleton.joint_names == SMPLH22.joint_names
    assert clip.skeleton.name == "smplh22" and clip.body_only and clip.reactor is not None
    rec = clip.meta["history"][-1]
    assert rec["verb"] == "convert" and rec["units"] == "cmu" and rec["skip_frames"] == 1
    assert rec["source_fps"] == pytest.approx(120, rel=1e-4) and rec["fps"] == 20.0
    assert len(rec["sources"]) == 2


def test_cmu_pair_is_physically_sensible(cmu_clip_path):
    clip = load_pair(cmu_clip_path)
    sk = clip.skeleton
    head, toes = sk.index("head"), list(sk.toes)
    for x in (clip.actor, clip.reactor):
        # Rigid bones: a bone's length varies < 1e-5 m over the clip (float32 storage round-off).
        bl = sk.bone_lengths(x)
        assert np.ptp(bl, axis=0).max() < 1e-5
        # Upright in Z: the head joint (skull base) 1.3-1.65 m above the lower toe in every frame.
        above = x[:, head, 2] - x[:, toes, 2].min(axis=1)
        assert above.min() > 1.3 and above.max() < 1.65
        # The toes touch z = 0 and never go below it (1e-6 m: float32).
        assert abs(x[:, toes, 2].min()) < 1e-6 and x[:, sk.ankles + sk.toes, 2].min() > -1e-6
    gap = np.linalg.norm(clip.actor[:, 0, :2] - clip.reactor[:, 0, :2], axis=1)
    # README: the pelvises come from about 1.98 m to about 0.74 m apart (2 cm tolerance).
    assert gap.max() == pytest.approx(1.98, abs=0.02) and gap.min() == pytest.approx(0.74, abs=0.02)


def test_cmu_axes_stay_right_handed(cmu_clip_path):
    # The subjects walk forward: left hip to the left of the walking direction. A mirrored
    # (left-handed) axis change would have them walk backwards.
    clip = load_pair(cmu_clip_path)
    sk = clip.skeleton
    for x in (clip.actor, clip.reactor):
        left = x[:10, sk.index("left_hip")] - x[:10, sk.index("right_hip")]
        forward = np.cross(left, [0.0, 0.0, 1.0])
        velocity = x[1:11, 0] - x[:10, 0]
        assert (np.sum(forward * velocity, axis=1) > 0).all()


def test_cmu_tpose_frame_detected(cmu_pair):
    m = read_bvh(cmu_pair[0])
    assert is_tpose_frame(m, 0) and not is_tpose_frame(m, 1)


def test_cmu_source_rate_and_source_skeleton(cmu_pair):
    clip = convert_bvh(cmu_pair[0], config=ConvertConfig(fps=None, skeleton="source"))
    assert clip.actor_only and clip.skeleton.name == "cmu31" and clip.num_frames == 303
    assert clip.fps == pytest.approx(120, rel=1e-4) and clip.body_only


def test_resampling_interpolates_between_source_frames(cmu_pair):
    # At 120 -> 20 fps the source and target times almost coincide every 6th frame; 50 fps does not:
    # frame k at 50 fps lies between source frames, and slerp puts the joints between theirs.
    src = convert_bvh(cmu_pair[0], config=ConvertConfig(fps=None, floor="none"))
    fifty = convert_bvh(cmu_pair[0], config=ConvertConfig(fps=50.0, floor="none"))
    ft = 1 / src.fps
    for k in (1, 7, 33):
        t = k / 50
        i, u = int(t // ft), (t % ft) / ft
        lo, hi = src.actor[i], src.actor[i + 1]
        # Within 2 mm of linear interpolation of positions (slerp differs by the arc's sagitta).
        np.testing.assert_allclose(fifty.actor[k], (1 - u) * lo + u * hi, atol=2e-3)
        assert 0.05 < u < 0.95  # truly between frames


# A generic BVH in centimetres -----------------------------------------------------------------------


def test_cm_bvh_with_source_skeleton_and_auto_units(cli, cm_bvh, tmp_path):
    out = tmp_path / "dancer.npz"
    code, _, err = cli("convert", cm_bvh, "-o", out, "--skeleton", "source", "--units", "auto", "--quiet")
    assert code == 0, err
    clip = load_pair(out)
    rec = clip.meta["history"][-1]
    assert rec["units"] == "cm" and rec["scale_m_per_unit"] == 0.01 and rec["skip_frames"] == 0
    assert clip.skeleton.name == "bvh:dancer" and clip.skeleton.num_joints == len(_LIMBS)
    assert rec["height_m"][0] == pytest.approx(1.75, abs=1e-9)  # rest pose: toe tip to skull top
    # 40 frames at 30 fps (1.3 s) -> 27 frames at 20 fps.
    assert clip.num_frames == 27 and clip.actor_only
    sk = clip.skeleton
    x = clip.actor
    assert x[:, sk.index("Skull"), 2].min() > 1.3  # upright in Z: skull base over 1.3 m high
    assert abs(x[:, sk.ankles + sk.toes, 2].min()) < 1e-6  # feet on z = 0
    # Walking +Z in the Y-up file is walking -Y in the Z-up world (x, y, z) -> (x, -z, y).
    assert x[-1, 0, 1] - x[0, 0, 1] == pytest.approx(-1.3, abs=1e-3)
    np.testing.assert_allclose(np.ptp(sk.bone_lengths(x), axis=0), 0.0, atol=1e-5)


def test_auto_skip_drops_a_hand_written_first_frame(tmp_path):
    text = _cm_bvh_text()
    lines = text.splitlines()
    first = lines.index("MOTION") + 3
    vals = lines[first].split()
    # Frame 0: a hand-written pose (whole degrees) turned 90 degrees away from frame 1, like CMU's T-pose.
    lines[first] = " ".join(vals[:3] + ["90"] + ["0"] * (len(vals) - 4))
    path = tmp_path / "rest.bvh"
    path.write_text("\n".join(lines) + "\n")
    auto = convert_bvh(path, config=ConvertConfig(skeleton="source", fps=None))
    keep = convert_bvh(path, config=ConvertConfig(skeleton="source", fps=None, skip_frames=0))
    assert auto.meta["history"][-1]["skip_frames"] == 1 and auto.num_frames == 39 and keep.num_frames == 40
    # Captured frames are never dropped by `auto`: the unedited file keeps frame 0.
    orig = tmp_path / "orig.bvh"
    orig.write_text(text)
    assert convert_bvh(orig, config=ConvertConfig(skeleton="source", fps=None)).num_frames == 40


def test_cm_bvh_without_mapping_asks_for_source(cli, cm_bvh, tmp_path):
    out = tmp_path / "dancer.npz"
    code, _, err = cli("convert", cm_bvh, "-o", out)
    assert code == 2 and "--skeleton source" in err and not out.exists()
    _one_error_line(err)


def test_explicit_units_scale_positions_and_implausible_heights_are_refused(cm_bvh):
    cm = convert_bvh(cm_bvh, config=ConvertConfig(skeleton="source", units="cm", fps=None))
    auto = convert_bvh(cm_bvh, config=ConvertConfig(skeleton="source", units="auto", fps=None))
    np.testing.assert_allclose(cm.actor, auto.actor, atol=1e-6)
    # millimetres would make this person a tenth of its height: refused, with the height and the unit to try
    with pytest.raises(InputError, match=r"with --units mm, the actor stands 0\.1\d* m tall .*try --units cm"):
        convert_bvh(cm_bvh, config=ConvertConfig(skeleton="source", units="mm", fps=None))


def test_pair_with_different_frame_counts_is_refused(cli, tmp_path):
    a, b = tmp_path / "a.bvh", tmp_path / "b.bvh"
    a.write_text(_cm_bvh_text(frames=40))
    b.write_text(_cm_bvh_text(frames=39, seed=1))
    out = tmp_path / "ab.npz"
    code, _, err = cli("convert", a, b, "-o", out, "--skeleton", "source")
    assert code == 2 and "40 frames" in err and "39" in err and not out.exists()
    _one_error_line(err)


def test_generic_pair_converts(tmp_path):
    a, b = tmp_path / "a.bvh", tmp_path / "b.bvh"
    a.write_text(_cm_bvh_text(seed=0))
    b.write_text(_cm_bvh_text(seed=1))
    clip = convert_bvh(a, b, config=ConvertConfig(skeleton="source"))
    assert clip.reactor is not None and clip.reactor.shape == clip.actor.shape
    assert json.loads(json.dumps(clip.meta))["history"][-1]["frames"] == clip.num_frames


def test_config_is_checked():
    with pytest.raises(InputError, match="units"):
        ConvertConfig(units="furlong")
    with pytest.raises(InputError, match="skip_frames"):
        ConvertConfig(skip_frames=-1)
    with pytest.raises(InputError, match="fps"):
        ConvertConfig(fps=0.0)


# Bad input through the command line ---------------------------------------------------------------


def _set_value(text: str, line: int, k: int, token: str) -> str:
    """`text` with value `k` of line `line` (negative: from the end) replaced by `token`."""
    lines = text.splitlines()
    vals = lines[line].split()
    vals[k] = token
    lines[line] = " ".join(vals)
    return "\n".join(lines) + "\n"


_EDITS = {
    "truncated": lambda s: s[: int(len(s) * 0.7)],
    # The hierarchy declares one channel less than the frames hold.
    "channel_count": lambda s: s.replace(f"CHANNELS 3 {_ORDER}", "CHANNELS 2 Yrotation Xrotation", 1),
    "text": lambda s: _set_value(s, -3, 7, "abc"),
    "nan": lambda s: _set_value(s, -1, 3, "nan"),
}


@pytest.mark.parametrize("kind", [*_EDITS, "missing"])
def test_bad_bvh_gives_one_error_line_and_no_output(cli, tmp_path, kind):
    path = tmp_path / "bad.bvh"
    if kind != "missing":
        path.write_text(_EDITS[kind](_cm_bvh_text()))
    out = tmp_path / "bad.npz"
    code, _, err = cli("convert", path, "-o", out, "--skeleton", "source")
    assert code == 2, err
    _one_error_line(err)
    assert not out.exists() and not list(tmp_path.glob("*.npz"))


def test_truncated_cmu_file(cli, cmu_pair, tmp_path):
    text = cmu_pair[0].read_text()
    path = tmp_path / "cut.bvh"
    path.write_text(text[: len(text) // 2])
    out = tmp_path / "cut.npz"
    code, _, err = cli("convert", path, "-o", out)
    assert code == 2 and "Frames: 304" in err and not out.exists()
    _one_error_line(err)


def test_existing_output_is_kept_without_overwrite(cli, cm_bvh, tmp_path):
    out = tmp_path / "keep.npz"
    out.write_bytes(b"precious")
    code, _, err = cli("convert", cm_bvh, "-o", out, "--skeleton", "source")
    assert code == 2 and "--overwrite" in err and out.read_bytes() == b"precious"
    _one_error_line(err)
    code, _, err = cli("convert", cm_bvh, "-o", out, "--skeleton", "source", "--overwrite", "--quiet")
    assert code == 0, err
    assert load_pair(out).num_frames == 27
