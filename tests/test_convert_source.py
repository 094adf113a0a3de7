"""Any BVH: a generic skeleton's rest pose from its OFFSETs, toe-less feet on their soles, scene keys.

The issue's case is a 19-joint BVH in centimetres with ZXY channels and no toe joints. The test makes
one from the real CMU pair at test time (by forward kinematics: each kept joint keeps its CMU world
rotation), so no converted data is stored, and holds ``convert`` + ``track --stats`` to the issue's
bounds: kinematic ground penetration at most 10 mm, tracking error at most 40 mm.
"""

import json

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from remos_sim.errors import InputError
from remos_sim.motion.bvh import (
    forward_kinematics,
    hierarchy_from_parents,
    local_rotations,
    local_translations,
    motion_from_local,
    read_bvh,
    write_bvh,
)
from remos_sim.motion.clip import load_pair, save_pair
from remos_sim.motion.convert import ConvertConfig, convert_motions
from remos_sim.motion.units import Y_UP_TO_Z_UP
from remos_sim.skeleton import ANKLE_HEIGHT

CM_PER_CMU_UNIT = 2.54 / 0.45
# The 19 joints: new name -> (CMU joint, new parent). No toes, no fingers, one neck joint.
TOELESS19 = {
    "Hips": ("Hips", None), "LeftUpLeg": ("LeftUpLeg", "Hips"), "LeftLeg": ("LeftLeg", "LeftUpLeg"),
    "LeftFoot": ("LeftFoot", "LeftLeg"), "RightUpLeg": ("RightUpLeg", "Hips"), "RightLeg": ("RightLeg", "RightUpLeg"),
    "RightFoot": ("RightFoot", "RightLeg"), "Spine": ("Spine", "Hips"), "Spine1": ("Spine1", "Spine"),
    "Neck": ("Neck1", "Spine1"), "Head": ("Head", "Neck"), "LeftShoulder": ("LeftShoulder", "Spine1"),
    "LeftArm": ("LeftArm", "LeftShoulder"), "LeftForeArm": ("LeftForeArm", "LeftArm"),
    "LeftHand": ("LeftHand", "LeftForeArm"), "RightShoulder": ("RightShoulder", "Spine1"),
    "RightArm": ("RightArm", "RightShoulder"), "RightForeArm": ("RightForeArm", "RightArm"),
    "RightHand": ("RightHand", "RightForeArm"),
}  # fmt: skip


def toeless_bvh(cmu_path, out_path):
    """A 19-joint, centimetre, ZXY, toe-less BVH with the motion of a CMU BVH file."""
    m = read_bvh(cmu_path)
    h = m.hierarchy
    fk = forward_kinematics(h, local_rotations(m), local_translations(m))
    names = list(TOELESS19)
    src = [h.index(TOELESS19[n][0]) for n in names]
    parents = [-1 if TOELESS19[n][1] is None else names.index(TOELESS19[n][1]) for n in names]
    rest = h.rest_positions() * CM_PER_CMU_UNIT
    offsets = np.zeros((len(names), 3))
    for j, p in enumerate(parents[1:], start=1):
        offsets[j] = rest[src[j]] - rest[src[p]]
    N = m.num_frames
    R_w = Rotation.from_quat(fk.rotations[:, src][..., [1, 2, 3, 0]].reshape(-1, 4)).as_matrix().reshape(N, -1, 3, 3)
    local = R_w.copy()
    for j, p in enumerate(parents[1:], start=1):
        local[:, j] = np.swapaxes(R_w[:, p], -1, -2) @ R_w[:, j]
    quat = Rotation.from_matrix(local.reshape(-1, 3, 3)).as_quat().reshape(N, -1, 4)[..., [3, 0, 1, 2]]
    trans = np.repeat(offsets[None], N, axis=0)
    trans[:, 0] = fk.positions[:, 0] * CM_PER_CMU_UNIT
    feet = [names.index("LeftFoot"), names.index("RightFoot")]
    sites = [rest[h.index(t)] - rest[h.index(f)]
             for t, f in (("LeftToeBase", "LeftFoot"), ("RightToeBase", "RightFoot"))]
    hier = hierarchy_from_parents(names, parents, offsets, rotation_order="ZXY", end_site_parents=feet,
                                  end_site_offsets=np.asarray(sites))
    return write_bvh(motion_from_local(hier, quat, trans, frame_time=m.frame_time), out_path)


@pytest.fixture(scope="module")
def toeless_pair(cmu_pair, tmp_path_factory):
    d = tmp_path_factory.mktemp("toeless")
    return toeless_bvh(cmu_pair[0], d / "actor.bvh"), toeless_bvh(cmu_pair[1], d / "reactor.bvh")


def test_the_test_file_has_the_issues_shape(toeless_pair):
    m = read_bvh(toeless_pair[0])
    h = m.hierarchy
    assert h.num_joints == 19 and not any("toe" in n.lower() for n in h.names)
    assert all(ch[-3:] == ("Zrotation", "Xrotation", "Yrotation") for ch in h.channels)
    height_cm = np.ptp(h.rest_positions(end_sites=True)[:, 1])
    assert 100 < height_cm < 220  # centimetres (ankle to neck top: no head End Site)


def test_toeless_cm_zxy_bvh_stands_on_its_soles_and_tracks(toeless_pair, cli, tmp_path):
    """The issue's numbers (before: penetration 100 mm mean, tracking error 74.5 mm)."""
    pair, sim, stats = tmp_path / "pair.npz", tmp_path / "sim.npz", tmp_path / "stats.json"
    code, out, err = cli("convert", *toeless_pair, "-o", pair, "--skeleton", "source")
    assert code == 0, err
    assert "units cm" in out
    code, out, err = cli("track", pair, "-o", sim, "--stats", stats)
    assert code == 0, err
    s = json.loads(stats.read_text())
    for person in ("actor", "reactor"):
        assert s["kinematic"][person]["ground_penetration_mm"]["max"] <= 10.0
        assert s["tracking"][person]["tracking_error_mm"]["mean"] <= 40.0
        assert s["tracking"][person]["fall_frame"] == -1
    clip = load_pair(pair)
    ankles = np.asarray(clip.skeleton.ankles)
    # the floor is under the soles: the lowest ankle stands the humanoid's ankle height above it
    np.testing.assert_allclose(clip.actor[:, ankles, 2].min(), ANKLE_HEIGHT, atol=1e-6)


# A small generic BVH whose first frame is not its rest pose ---------------------------------------

_NAMES = ("Hips", "LeftUpLeg", "LeftLeg", "LeftFoot", "RightUpLeg", "RightLeg", "RightFoot", "Spine", "Head",
          "LeftArm", "LeftHand", "RightArm", "RightHand")
_PARENTS = (-1, 0, 1, 2, 0, 4, 5, 0, 7, 7, 9, 7, 11)
_OFFSETS_CM = np.array([[0, 0, 0], [10, -5, 0], [0, -45, 0], [0, -42, 0], [-10, -5, 0], [0, -45, 0], [0, -42, 0],
                        [0, 20, 0], [0, 45, 0], [18, 35, 0], [55, 0, 0], [-18, 35, 0], [-55, 0, 0]], float)


def _bent_motion(frames=12):
    """Y up, cm, rest pose = the OFFSETs (a T-pose); every frame bends the knees and lowers the arms."""
    J = len(_NAMES)
    h = hierarchy_from_parents(_NAMES, _PARENTS, _OFFSETS_CM, rotation_order="ZXY")
    rot = np.zeros((frames, J, 3))
    t = np.linspace(0, 1, frames)
    for knee in (2, 5):
        rot[:, knee, 0] = 30 + 10 * t  # knee flexion about X [deg]
    rot[:, 9, 2], rot[:, 11, 2] = -70, 70  # arms down about Z
    quat = Rotation.from_euler("XYZ", rot.reshape(-1, 3), degrees=True).as_quat()
    quat = quat.reshape(frames, J, 4)[..., [3, 0, 1, 2]]
    trans = np.repeat(_OFFSETS_CM[None], frames, axis=0)
    trans[:, 0] = [0, 95, 0]
    return motion_from_local(h, quat, trans, frame_time=1 / 20)


def test_generic_rest_pose_comes_from_the_offsets_not_the_first_frame(tmp_path):
    from remos_sim.physics.mjcf import person_geometry

    clip = convert_motions(_bent_motion(), config=ConvertConfig(skeleton="source", fps=None, skip_frames=0))
    want = _OFFSETS_CM * 0.01 @ Y_UP_TO_Z_UP.T  # metres, Z up
    np.testing.assert_allclose(np.asarray(clip.skeleton.rest_offsets), want, atol=1e-12)
    geom = person_geometry(clip.skeleton, clip.actor.astype(np.float64))
    for j in (2, 3, 5, 6, 10, 12):  # single-child bones: the rest direction of the OFFSETs, not the bent frame
        d = geom.offsets[j] / np.linalg.norm(geom.offsets[j])
        np.testing.assert_allclose(d, want[j] / np.linalg.norm(want[j]), atol=1e-6)
    # the motion file keeps the rest pose: the skeleton read back is the same
    save_pair(clip, tmp_path / "c.npz")
    back = load_pair(tmp_path / "c.npz")
    assert back.skeleton == clip.skeleton and back.skeleton.rest_offsets is not None


def test_toeless_humanoid_keeps_its_soles_level(tmp_path):
    """A toe-less ankle gets hinges; the retargeted foot is level (yaw of its shin), joints unchanged."""
    from remos_sim.physics.mjcf import person_geometry
    from remos_sim.physics.retarget import PersonKinematics, retarget

    clip = convert_motions(_bent_motion(), config=ConvertConfig(skeleton="source", fps=None, skip_frames=0))
    x = clip.actor.astype(np.float64)
    kin = PersonKinematics(person_geometry(clip.skeleton, x))
    res = retarget(kin, x)
    assert res.residual_mm.max() < 1.0
    for a in clip.skeleton.ankles:
        body = kin.body_ids[a]
        assert kin.model.body_jntnum[body] == 3
        for q in res.qpos:
            kin.forward(q)
            up = kin.data.xmat[body].reshape(3, 3)[:, 2]
            assert up[2] > np.cos(np.radians(1.0))  # the foot's z axis is vertical: a level sole


def test_end_frame_cuts_the_file_before_resampling():
    m = _bent_motion(frames=12)
    clip = convert_motions(m, config=ConvertConfig(skeleton="source", fps=None, skip_frames=2, end_frame=9))
    assert clip.num_frames == 7
    assert clip.meta["history"][-1]["end_frame"] == 9
    with pytest.raises(InputError, match="leave none"):
        convert_motions(m, config=ConvertConfig(skeleton="source", skip_frames=5, end_frame=5))


# Scene keys --------------------------------------------------------------------------------------

def test_scene_keys_of_a_bvh_actor_map_onto_convert_config(tmp_path):
    from remos_sim.pipeline import load_actor
    from remos_sim.scene import load_scene

    write_bvh(_bent_motion(frames=30), tmp_path / "mover.bvh")
    p = tmp_path / "s.toml"
    p.write_text('[actor]\nfile = "mover.bvh"\nskeleton = "source"\nunits = "cm"\nup = "y"\n'
                 "first_frame = 4\nend_frame = 24\nfps = 20.0\n")
    scene = load_scene(p)
    cfg = scene.actor.convert_config()
    assert (cfg.skeleton, cfg.units, cfg.up, cfg.skip_frames, cfg.end_frame) == ("source", "cm", "y", 4, 24)
    clip = load_actor(scene)
    assert clip.num_frames == 20 and clip.skeleton.name == "bvh:mover" and clip.skeleton.rest_offsets is not None
    assert load_scene(p).actor.convert_config() == cfg
    # the default maps a CMU file onto smplh52 and drops a T-pose frame
    p.write_text('[actor]\nfile = "mover.bvh"\n')
    cfg = load_scene(p).actor.convert_config()
    assert (cfg.skeleton, cfg.units, cfg.skip_frames, cfg.end_frame) == ("smplh52", "auto", "auto", None)


@pytest.mark.parametrize("text, message", [
    ('skeleton = "smplh"', "[actor].skeleton must be one of cmu, source"),
    ('units = "feet"', "[actor].units must be one of auto, m, cm"),
    ('up = "x"', "[actor].up must be one of y, z"),
    ("first_frame = -1", "actor.first_frame must be >= 0"),
    ("first_frame = 5\nend_frame = 5", "actor.end_frame must be above actor.first_frame"),
])
def test_bad_bvh_scene_keys_are_one_error_line(tmp_path, cli, text, message):
    write_bvh(_bent_motion(), tmp_path / "mover.bvh")
    p = tmp_path / "s.toml"
    p.write_text(f'[actor]\nfile = "mover.bvh"\n{text}\n')
    code, _, err = cli("run", p, "-o", tmp_path / "out")
    assert code == 2 and err.startswith("error:") and message in err and err.count("\n") == 1
    assert not (tmp_path / "out").exists()


def test_bvh_keys_need_a_bvh_actor(tmp_path):
    from remos_sim.scene import load_scene

    p = tmp_path / "s.toml"
    p.write_text('[actor]\nfamily = "handshake"\nunits = "cm"\n')
    with pytest.raises(InputError, match="actor.units applies to a BVH actor"):
        load_scene(p)


def test_a_source_skeleton_scene_says_it_needs_a_checkpoint_on_its_joints(tmp_path, cli):
    write_bvh(_bent_motion(frames=60), tmp_path / "mover.bvh")
    p = tmp_path / "s.toml"
    p.write_text('[actor]\nfile = "mover.bvh"\nskeleton = "source"\n[export]\nrender = false\nreport = false\n')
    code, out, err = cli("run", p, "-o", tmp_path / "out")
    assert code == 2 and err.startswith("error:") and err.count("\n") == 1
    assert "needs a checkpoint trained on them" in err
    assert load_pair(tmp_path / "out" / "actor.npz").skeleton.name == "bvh:mover"
