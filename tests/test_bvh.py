"""BVH parse, write and forward kinematics, against a plain float64 matrix reference."""

from __future__ import annotations

import numpy as np
import pytest

from remos_sim.errors import InputError, OutputExistsError
from remos_sim.motion.bvh import (
    BvhHierarchy,
    BvhMotion,
    bvh_positions,
    hierarchy_from_parents,
    local_rotations,
    local_translations,
    motion_from_local,
    read_bvh,
    resample_bvh,
    resample_times,
    write_bvh,
)
from remos_sim.motion.units import UNIT_SCALES, Y_UP_TO_Z_UP, guess_units, up_to_z

# A hierarchy with every oddity the reader must handle: rotation orders, a single-axis joint, a
# non-root joint with position channels, a joint without channels, several End Sites.
ODD_BVH = """\
HIERARCHY
ROOT root
{
  OFFSET 1.0 2.0 3.0
  CHANNELS 6 Zposition Xrotation Xposition Yrotation Yposition Zrotation
  JOINT a
  {
    OFFSET 0 10 0
    CHANNELS 3 Yrotation Xrotation Zrotation
    JOINT b
    {
      OFFSET 4 0 1
      CHANNELS 1 Zrotation
      End Site
      {
        OFFSET 0 3 0
      }
    }
  }
  JOINT c
  {
    OFFSET -2 -5 0.5
    CHANNELS 5 Xposition Yposition Xrotation Zrotation Yrotation
    JOINT d
    {
      OFFSET 0 -7 0
      End Site
      {
        OFFSET 1 -1 2
      }
    }
  }
}
MOTION
Frames: {frames}
Frame Time: 0.04
{values}
"""
ODD_C = 6 + 3 + 1 + 5


def _odd_text(values: np.ndarray) -> str:
    rows = "\n".join(" ".join(f"{x:.6f}" for x in row) for row in values)
    return ODD_BVH.replace("{frames}", str(len(values))).replace("{values}", rows)


def _rand_values(rng: np.random.Generator, n: int) -> np.ndarray:
    return rng.uniform(-170, 170, size=(n, ODD_C)).round(6)


def _elementary(axis: str, deg: float) -> np.ndarray:
    a = np.radians(deg)
    c, s = np.cos(a), np.sin(a)
    return {
        "X": np.array([[1, 0, 0], [0, c, -s], [0, s, c]]),
        "Y": np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]]),
        "Z": np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]),
    }[axis]


def _reference_fk(h: BvhHierarchy, values: np.ndarray) -> np.ndarray:
    """(N, J + E, 3) by 4x4 homogeneous matrices, one elementary rotation per channel, float64."""
    out = []
    for row in values:
        T_w = []
        for j, p in enumerate(h.parents):
            t = h.offsets[j].copy()
            R = np.eye(3)
            for k, c in enumerate(h.channels[j]):
                x = row[h.channel_starts[j] + k]
                if c.endswith("position"):
                    t["XYZ".index(c[0])] = x
                else:
                    R = R @ _elementary(c[0], x)
            T = np.eye(4)
            T[:3, :3], T[:3, 3] = R, t
            T_w.append(T if p < 0 else T_w[p] @ T)
        pts = [T[:3, 3] for T in T_w]
        pts += [(T_w[p] @ np.append(o, 1.0))[:3] for p, o in zip(h.end_site_parents, h.end_site_offsets, strict=True)]
        out.append(pts)
    return np.asarray(out)


@pytest.fixture
def odd_motion(tmp_path):
    path = tmp_path / "odd.bvh"
    path.write_text(_odd_text(_rand_values(np.random.default_rng(0), 7)))
    return read_bvh(path)


def test_parse_odd_hierarchy(odd_motion):
    h = odd_motion.hierarchy
    assert h.names == ("root", "a", "b", "c", "d")
    assert h.parents == (-1, 0, 1, 0, 3)
    assert h.channels[1] == ("Yrotation", "Xrotation", "Zrotation")
    assert h.channels[4] == ()
    assert h.end_site_parents == (2, 4)
    np.testing.assert_array_equal(h.end_site_offsets, [[0, 3, 0], [1, -1, 2]])
    assert h.num_channels == ODD_C and odd_motion.values.shape == (7, ODD_C)
    assert odd_motion.frame_time == pytest.approx(0.04)


def test_fk_matches_matrix_reference(odd_motion):
    # Tolerance 1e-9 [file units] on positions of magnitude ~100: float64 round-off only.
    got = bvh_positions(odd_motion, end_sites=True)
    want = _reference_fk(odd_motion.hierarchy, odd_motion.values)
    assert got.shape == (7, 5 + 2, 3)
    np.testing.assert_allclose(got, want, atol=1e-9)


def test_fk_matches_reference_on_cmu(cmu_pair):
    m = read_bvh(cmu_pair[0]).slice_frames(0, 20)
    np.testing.assert_allclose(bvh_positions(m, end_sites=True), _reference_fk(m.hierarchy, m.values), atol=1e-9)


def test_read_write_read_cmu_keeps_positions(cmu_pair, tmp_path):
    m = read_bvh(cmu_pair[0])
    out = write_bvh(m, tmp_path / "again.bvh")
    m2 = read_bvh(out)
    assert m2.hierarchy.names == m.hierarchy.names and m2.hierarchy.channels == m.hierarchy.channels
    assert m2.num_frames == m.num_frames == 304 and m2.frame_time == m.frame_time
    # SPEC: read, write, read keeps joint positions within 1e-5 m (CMU units 0.0564 m).
    scale = UNIT_SCALES["cmu"]
    p, p2 = bvh_positions(m, end_sites=True) * scale, bvh_positions(m2, end_sites=True) * scale
    assert np.abs(p - p2).max() < 1e-5


def test_round_trip_odd_hierarchy(odd_motion, tmp_path):
    m2 = read_bvh(write_bvh(odd_motion, tmp_path / "odd2.bvh"))
    np.testing.assert_allclose(bvh_positions(m2, end_sites=True), bvh_positions(odd_motion, end_sites=True), atol=1e-7)


def test_write_refuses_existing_file(odd_motion, tmp_path):
    path = tmp_path / "x.bvh"
    path.write_text("keep")
    with pytest.raises(OutputExistsError):
        write_bvh(odd_motion, path)
    assert path.read_text() == "keep"
    write_bvh(odd_motion, path, overwrite=True)
    assert read_bvh(path).num_frames == 7


def test_non_depth_first_hierarchy_writes_depth_first(tmp_path):
    # SMPL order (pelvis, left_hip, right_hip, spine1, left_knee, ...) is not depth-first.
    names, parents = ("pelvis", "l_hip", "r_hip", "spine", "l_knee", "r_knee"), (-1, 0, 0, 0, 1, 2)
    offsets = np.array([[0, 0, 0], [1, -1, 0], [-1, -1, 0], [0, 1, 0], [0, -4, 0], [0, -4, 0]], dtype=float)
    h = hierarchy_from_parents(names, parents, offsets, rotation_order="XZY")
    rng = np.random.default_rng(1)
    m = BvhMotion(hierarchy=h, frame_time=0.05, values=rng.uniform(-90, 90, (4, h.num_channels)))
    m2 = read_bvh(write_bvh(m, tmp_path / "smpl.bvh"))
    assert m2.hierarchy.names == ("pelvis", "l_hip", "l_knee", "r_hip", "r_knee", "spine")
    p, p2 = bvh_positions(m), bvh_positions(m2)
    for j, n in enumerate(names):
        np.testing.assert_allclose(p2[:, m2.hierarchy.index(n)], p[:, j], atol=1e-7)


def test_motion_from_local_inverts_local_transforms(odd_motion):
    # Joint b has only a Z channel, so its rotation is representable; every joint round-trips.
    q, t = local_rotations(odd_motion), local_translations(odd_motion)
    m2 = motion_from_local(odd_motion.hierarchy, q, t, frame_time=odd_motion.frame_time)
    np.testing.assert_allclose(bvh_positions(m2, end_sites=True), bvh_positions(odd_motion, end_sites=True), atol=1e-9)


def test_motion_from_local_refuses_unrepresentable_rotation(odd_motion):
    q = local_rotations(odd_motion)
    q[:, 2] = [np.cos(0.3), np.sin(0.3), 0, 0]  # joint b (Zrotation only) turned about X
    with pytest.raises(InputError, match="'b'"):
        motion_from_local(odd_motion.hierarchy, q, local_translations(odd_motion), frame_time=0.04)


def test_resample_slerps_rotations_not_drops_frames():
    # Constant angular velocity about a fixed axis and constant root velocity: slerp and linear
    # interpolation are exact at any time, so 120 -> 50 fps (no common frames) must hit the analytic
    # angles within 1e-9 deg; frame dropping or Euler-angle lerp through the wrap would not.
    h = hierarchy_from_parents(("root", "arm"), (-1, 0), np.array([[0, 0, 0], [0, 5, 0]]), rotation_order="ZYX")
    n, ft = 121, 1 / 120
    t = np.arange(n) * ft
    v = np.zeros((n, h.num_channels))
    v[:, 0] = 30 * t  # Xposition [units/s]
    v[:, 3] = ((200 * t + 180) % 360) - 180  # root Zrotation at 200 deg/s, wrapped to [-180, 180)
    v[:, 7] = 90 * t  # arm Yrotation
    m = BvhMotion(hierarchy=h, frame_time=ft, values=v)
    r = resample_bvh(m, 50.0)
    t2 = resample_times(n, ft, 50.0)
    assert r.num_frames == len(t2) == 51 and r.frame_time == pytest.approx(0.02)
    ref = np.zeros((len(t2), h.num_channels))
    ref[:, 0], ref[:, 3], ref[:, 7] = 30 * t2, ((200 * t2 + 180) % 360) - 180, 90 * t2
    np.testing.assert_allclose(
        bvh_positions(r), bvh_positions(BvhMotion(hierarchy=h, frame_time=0.02, values=ref)), atol=1e-9
    )


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (lambda s: s[: s.index("JOINT c")], "ends inside"),
        (lambda s: s[: s.index("Frame Time") + 17], "Frames: 7 but 0"),
        (lambda s: s[: s.index("MOTION") + 20], "Frame Time"),
        (lambda s: s[: len(s) - 30], "a frame has 1[0-4] values but the hierarchy has 15"),
        (lambda s: s[: s.rindex("\n", 0, len(s) - 1)] + "\n", "Frames: 7 but 6"),
        (lambda s: s.replace("CHANNELS 1 Zrotation", "CHANNELS 2 Zrotation"), "not a channel name"),
        (lambda s: s.replace("OFFSET 4 0 1", "OFFSET 4 zero 1"), "expected a number"),
        (lambda s: s.replace("Frame Time: 0.04", "Frame Time: -1"), "Frame Time"),
        (lambda s: s.replace("HIERARCHY", "HIERARCHI"), "not a BVH file"),
        (lambda s: s.replace("Xposition Yposition Xrotation", "Xposition Xposition Xrotation"), "repeats"),
    ],
)
def test_malformed_hierarchy_is_input_error(tmp_path, edit, message):
    path = tmp_path / "bad.bvh"
    path.write_text(edit(_odd_text(_rand_values(np.random.default_rng(2), 7))))
    with pytest.raises(InputError, match=message):
        read_bvh(path)


def test_values_with_text_nan_or_wrong_count_are_input_errors(tmp_path):
    v = _rand_values(np.random.default_rng(3), 3)
    good = _odd_text(v)
    lines = good.splitlines()
    for bad_line, message in [
        (lines[-1] + " 1.0", "16 values but the hierarchy has 15"),
        (lines[-1].replace(lines[-1].split()[4], "abc", 1), "value 5 must be a number"),
        (lines[-1].replace(lines[-1].split()[2], "nan", 1), "must be finite"),
    ]:
        path = tmp_path / "bad.bvh"
        path.write_text("\n".join(lines[:-1] + [bad_line]) + "\n")
        with pytest.raises(InputError, match=message):
            read_bvh(path)


def test_units_and_axes():
    # Y up -> Z up is a proper rotation (right-handed stays right-handed): y -> z, z -> -y.
    assert np.linalg.det(Y_UP_TO_Z_UP) == pytest.approx(1.0)
    np.testing.assert_array_equal(up_to_z(np.array([[1.0, 2.0, 3.0]]), "y"), [[1.0, -3.0, 2.0]])
    assert guess_units(1.75) == "m" and guess_units(175) == "cm" and guess_units(1750) == "mm"
    assert guess_units(69) == "inch" and guess_units(30) == "cmu"
    with pytest.raises(InputError, match="--units"):
        guess_units(0.3)
