"""USD export: a valid stage whose capsules are MuJoCo's geoms at every frame, and a golden file."""

from __future__ import annotations

import json
import os
import re
from pathlib import Path

import numpy as np
import pytest

mujoco = pytest.importorskip("mujoco")
pxr = pytest.importorskip("pxr")
from pxr import Gf, Usd, UsdGeom  # noqa: E402

from remos_sim.errors import InputError  # noqa: E402
from remos_sim.export.demo_scene import write_demo_sim  # noqa: E402
from remos_sim.export.simdata import geom_poses, load_sim  # noqa: E402
from remos_sim.export.usd import UsdExportConfig, build_stage, export_usd, validate_stage  # noqa: E402

GOLDEN = Path(__file__).parent / "golden" / "tiny_scene.usda"
STATS = {"tracking_error_mm": 41.5, "penetration": {"inter_person_mm": 3.25, "ground_mm": 0.5}, "frames": 20}


@pytest.fixture(scope="module")
def sim_path(tmp_path_factory) -> Path:
    d = tmp_path_factory.mktemp("usd")
    path = write_demo_sim(d / "SIM.npz", num_frames=20, fps=25.0)
    (d / "STATS.json").write_text(json.dumps(STATS))
    return path


@pytest.fixture(scope="module")
def scene(sim_path):
    return load_sim(sim_path)


@pytest.fixture(scope="module")
def usdc(scene, tmp_path_factory) -> Path:
    return export_usd(scene, tmp_path_factory.mktemp("out") / "scene.usdc")


def _geom_ids(model) -> dict[str, int]:
    return {mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g): g for g in range(model.ngeom)}


def test_stage_passes_usd_validation_and_has_the_metadata(scene, usdc):
    stage = Usd.Stage.Open(str(usdc))
    assert validate_stage(stage) == []
    assert UsdGeom.GetStageUpAxis(stage) == UsdGeom.Tokens.z
    assert UsdGeom.GetStageMetersPerUnit(stage) == 1.0
    assert stage.GetTimeCodesPerSecond() == 25.0
    assert (stage.GetStartTimeCode(), stage.GetEndTimeCode()) == (0, scene.num_frames - 1)
    assert stage.GetDefaultPrim().GetPath() == "/World"
    data = stage.GetRootLayer().customLayerData["remos_sim"]
    assert data["checkpoint"] == "models/demo.safetensors" and data["seed"] == 7
    assert data["settings"]["track"]["settings"]["kp"] == 300.0
    assert data["metrics"] == {"tracking_error_mm": 41.5, "penetration.inter_person_mm": 3.25,
                               "penetration.ground_mm": 0.5, "frames": 20.0}


def test_validation_catches_a_bad_stage():
    # The validator call must be live: a stage without metadata has errors.
    assert validate_stage(Usd.Stage.CreateInMemory()) != []


@pytest.mark.parametrize("which", ["Sim", "Ghost"])
def test_read_back_capsules_match_mujoco_geoms_at_every_frame(scene, usdc, which):
    """Every gprim of both persons sits at MuJoCo's geom pose (mj_kinematics) within 1e-5 m (the
    ``native`` shapes variant: UsdGeom capsules)."""
    stage = Usd.Stage.Open(str(usdc))
    stage.GetPrimAtPath("/World").GetVariantSet("shapes").SetVariantSelection("native")
    qpos = scene.qpos if which == "Sim" else scene.target_qpos
    xpos, xmat = geom_poses(scene.model, qpos)
    ids = _geom_ids(scene.model)
    cache = UsdGeom.XformCache()
    seen, capsules = set(), 0
    for person in ("Actor", "Reactor"):
        for prim in Usd.PrimRange(stage.GetPrimAtPath(f"/World/{person}/{which}/Body")):
            name = prim.GetCustomDataByKey("mujoco:geom")
            if name is None:
                continue
            g = ids[name]
            seen.add(g)
            assert name.startswith(person.lower() + "/")
            if prim.IsA(UsdGeom.Capsule):
                capsules += 1
                cap = UsdGeom.Capsule(prim)
                assert cap.GetAxisAttr().Get() == "Z"
                assert cap.GetRadiusAttr().Get() == pytest.approx(scene.model.geom_size[g, 0], abs=1e-12)
                assert cap.GetHeightAttr().Get() == pytest.approx(2 * scene.model.geom_size[g, 1], abs=1e-12)
            for t in range(scene.num_frames):
                cache.SetTime(Usd.TimeCode(t))
                m = np.array(cache.GetLocalToWorldTransform(prim))
                np.testing.assert_allclose(m[3, :3], xpos[t, g], atol=1e-5)
                if prim.IsA(UsdGeom.Capsule):  # the capsule's end points too (its axis)
                    h = scene.model.geom_size[g, 1]
                    np.testing.assert_allclose(m[3, :3] + h * m[2, :3], xpos[t, g] + h * xmat[t, g, :, 2],
                                               atol=1e-5)
    person_geoms = {g for g in range(scene.model.ngeom) if scene.body_person[scene.model.geom_bodyid[g]]}
    assert seen == person_geoms and capsules > 30


def test_usda_and_usdc_hold_the_same_scene(scene, usdc, tmp_path):
    usda = export_usd(scene, tmp_path / "scene.usda")
    assert usda.read_text().startswith("#usda 1.0")
    assert usdc.read_bytes()[:8] == b"PXR-USDC"
    a, c = Usd.Stage.Open(str(usda)), Usd.Stage.Open(str(usdc))
    pa = [str(p.GetPath()) for p in a.Traverse()]
    assert pa == [str(p.GetPath()) for p in c.Traverse()]
    attr = "/World/Reactor/Sim/Body/pelvis.xformOp:translate"
    for t in (0, 7, 19):
        assert a.GetAttributeAtPath(attr).Get(t) == c.GetAttributeAtPath(attr).Get(t)


def test_display_variant_switches_the_ghost(usdc):
    stage = Usd.Stage.Open(str(usdc))
    vset = stage.GetPrimAtPath("/World").GetVariantSets().GetVariantSet("display")
    assert vset.GetVariantNames() == ["ghost", "sim", "sim_and_ghost"]
    assert vset.GetVariantSelection() == "sim_and_ghost"

    def visible(path):
        return UsdGeom.Imageable(stage.GetPrimAtPath(path)).ComputeVisibility() != UsdGeom.Tokens.invisible

    for sel, sim, ghost in (("sim_and_ghost", True, True), ("sim", True, False), ("ghost", False, True)):
        vset.SetVariantSelection(sel)
        for p in ("Actor", "Reactor"):
            assert visible(f"/World/{p}/Sim/Body/pelvis") == sim
            assert visible(f"/World/{p}/Ghost/Body/pelvis") == ghost
            assert visible(f"/World/{p}/Ghost/Joints") == ghost


def test_colours_and_ghost_opacity(usdc):
    stage = Usd.Stage.Open(str(usdc))
    red = UsdGeom.Gprim(stage.GetPrimAtPath("/World/Actor/Sim/Body/pelvis/spine1")).GetDisplayColorAttr().Get()[0]
    blue = UsdGeom.Gprim(stage.GetPrimAtPath("/World/Reactor/Sim/Body/pelvis/spine1")).GetDisplayColorAttr().Get()[0]
    assert red[0] > 0.5 > red[2] and blue[2] > 0.5 > blue[0]
    ghost = UsdGeom.Gprim(stage.GetPrimAtPath("/World/Actor/Ghost/Body/pelvis/spine1"))
    assert ghost.GetDisplayOpacityAttr().Get()[0] == pytest.approx(0.3)


def test_joints_and_contacts_per_frame(scene, usdc):
    stage = Usd.Stage.Open(str(usdc))
    joints = UsdGeom.Points(stage.GetPrimAtPath("/World/Actor/Sim/Joints")).GetPointsAttr()
    ghost = UsdGeom.Points(stage.GetPrimAtPath("/World/Reactor/Ghost/Joints")).GetPointsAttr()
    pts = UsdGeom.Points(stage.GetPrimAtPath("/World/Contacts/Touch")).GetPointsAttr()
    gpts = UsdGeom.Points(stage.GetPrimAtPath("/World/Contacts/Ground")).GetPointsAttr()
    arrows = UsdGeom.BasisCurves(stage.GetPrimAtPath("/World/Contacts/TouchForce"))
    scale = stage.GetPrimAtPath("/World/Contacts").GetCustomDataByKey("remos:force_scale_m_per_N")
    c = scene.contacts
    ground = ((c.part1 == "ground") | (c.part2 == "ground")) & ~c.near
    counts = [0, 0]
    for t in range(scene.num_frames):
        np.testing.assert_allclose(np.array(joints.Get(t)), scene.joints_sim("actor")[t], atol=1e-6)
        np.testing.assert_allclose(np.array(ghost.Get(t)), scene.clip.reactor[t], atol=1e-6)
        sel = (c.frame == t) & ~ground & ~c.near
        np.testing.assert_allclose(np.array(pts.Get(t)).reshape(-1, 3), c.pos_w[sel], atol=1e-6)
        np.testing.assert_allclose(np.array(gpts.Get(t)).reshape(-1, 3), c.pos_w[(c.frame == t) & ground],
                                   atol=1e-6)
        a = np.array(arrows.GetPointsAttr().Get(t)).reshape(-1, 2, 3)
        assert list(arrows.GetCurveVertexCountsAttr().Get(t)) == [2] * int(sel.sum())
        np.testing.assert_allclose(np.linalg.norm(a[:, 1] - a[:, 0], axis=-1), c.force[sel] * scale, rtol=1e-5)
        counts[0] += int(sel.sum())
        counts[1] += int(((c.frame == t) & ground).sum())
    assert counts[0] > 0 and counts[1] > 0  # the demo has both kinds, and empty frames too
    assert any(len(pts.Get(t)) == 0 for t in range(scene.num_frames))


def test_camera_sees_both_persons_at_every_frame(scene, usdc):
    stage = Usd.Stage.Open(str(usdc))
    cam = UsdGeom.Camera(stage.GetPrimAtPath("/World/Camera")).GetCamera(Usd.TimeCode.Default())
    frustum = cam.frustum
    for p in ("actor", "reactor"):
        for t in range(scene.num_frames):
            for x in scene.joints_sim(p)[t]:
                assert frustum.Intersects(Gf.Vec3d(*map(float, x)))
    assert not frustum.Intersects(Gf.Vec3d(50.0, 50.0, 1.0))


def test_ground_covers_the_feet(scene, usdc):
    stage = Usd.Stage.Open(str(usdc))
    pts = np.array(UsdGeom.Mesh(stage.GetPrimAtPath("/World/Ground")).GetPointsAttr().Get())
    assert np.all(pts[:, 2] == 0)
    for p in ("actor", "reactor"):
        xy = scene.joints_sim(p)[..., :2].reshape(-1, 2)
        assert np.all(xy > pts[:, :2].min(0)) and np.all(xy < pts[:, :2].max(0))


# The golden file --------------------------------------------------------------------------------

def _tiny_sim(path: Path) -> Path:
    """Two one-link persons (a free pelvis with a capsule and a box, a hinged thigh), 3 frames."""
    spec = mujoco.MjSpec()
    spec.worldbody.add_geom(name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[0, 0, 1])
    for person, x in (("actor", 0.0), ("reactor", 1.0)):
        b = spec.worldbody.add_body(name=f"{person}/pelvis", pos=[x, 0, 1])
        b.add_freejoint()
        b.add_geom(name=f"{person}/torso", type=mujoco.mjtGeom.mjGEOM_CAPSULE, fromto=[0, 0, 0, 0, 0, 0.5],
                   size=[0.1, 0, 0])
        c = b.add_body(name=f"{person}/thigh", pos=[0, 0.1, 0])
        c.add_joint(name=f"{person}/hip", type=mujoco.mjtJoint.mjJNT_HINGE, axis=[0, 1, 0])
        c.add_geom(name=f"{person}/thigh", type=mujoco.mjtGeom.mjGEOM_CAPSULE, fromto=[0, 0, 0, 0, 0, -0.45],
                   size=[0.06, 0, 0])
        c.add_geom(name=f"{person}/foot", type=mujoco.mjtGeom.mjGEOM_BOX, pos=[0.05, 0, -0.5],
                   size=[0.1, 0.05, 0.03])
    spec.compile()
    xml = spec.to_xml()
    m = mujoco.MjModel.from_xml_string(xml)
    N = 3
    q = np.tile(m.qpos0, (N, 1))
    q[:, 0] += [0.0, 0.05, 0.1]  # the actor walks along x
    q[:, 7] = [0.0, 0.3, 0.6]  # its hip swings
    q[:, 8 + 3:8 + 7] = [np.cos(np.pi / 2), 0, 0, np.sin(np.pi / 2)]  # the reactor faces the actor
    d = mujoco.MjData(m)
    xs = []
    for i in range(N):
        d.qpos[:] = q[i]
        mujoco.mj_kinematics(m, d)
        xs.append(d.xpos[1:].copy())
    xs = np.asarray(xs, np.float32)  # bodies: actor pelvis, thigh, reactor pelvis, thigh
    names = ["pelvis", "left_hip", "left_ankle", "right_ankle", "left_wrist", "right_wrist"]
    parents = [-1, 0, 1, 0, 0, 0]

    def joints(a, b):  # six generic joints on the two bodies of a person
        return np.stack([xs[:, a], xs[:, b], xs[:, b], xs[:, b], xs[:, a], xs[:, a]], axis=1)

    arrays = {
        "actor": joints(0, 1), "reactor": joints(2, 3), "actor_sim": joints(0, 1), "reactor_sim": joints(2, 3),
        "fps": np.asarray(10.0, np.float32), "joint_names": np.asarray(names),
        "parents": np.asarray(parents, np.int32), "skeleton": np.asarray("tiny"), "body_only": np.asarray(True),
        "actor_qpos": q[:, :8], "reactor_qpos": q[:, 8:], "scene_mjcf": np.asarray(xml),
        "sim_unstable_frame": np.asarray(-1, np.int32),
        "meta_json": np.asarray(json.dumps({"history": [{"verb": "sample", "seed": 3}]})),
        "contact_frame": np.asarray([1], np.int32), "contact_part1": np.asarray(["actor:thigh"]),
        "contact_part2": np.asarray(["reactor:pelvis"]), "contact_pos": np.asarray([[0.5, 0, 1]], np.float32),
        "contact_normal": np.asarray([[1, 0, 0]], np.float32), "contact_depth": np.asarray([0.01], np.float32),
        "contact_force": np.asarray([200.0], np.float32),
    }
    np.savez(path, **arrays)
    return path


_NUMBER = re.compile(r"-?\d+(?:\.\d+)?(?:e[-+]?\d+)?")


def _split(text: str) -> tuple[list[str], np.ndarray]:
    return _NUMBER.split(text), np.asarray([float(x) for x in _NUMBER.findall(text)])


def test_golden_usda(tmp_path):
    """The tiny scene's .usda equals the golden file: text exactly, numbers within 1e-6."""
    out = export_usd(load_sim(_tiny_sim(tmp_path / "SIM.npz")), tmp_path / "tiny.usda")
    text = out.read_text()
    if os.environ.get("REMOS_UPDATE_GOLDEN") == "1":
        GOLDEN.write_text(text)
    golden = GOLDEN.read_text()
    (t_words, t_nums), (g_words, g_nums) = _split(text), _split(golden)
    assert t_words == g_words
    np.testing.assert_allclose(t_nums, g_nums, atol=1e-6, rtol=1e-6)
    # The golden itself says what the exporter promises.
    assert 'upAxis = "Z"' in golden and "metersPerUnit = 1" in golden and "timeCodesPerSecond = 10" in golden
    assert 'def Capsule "torso"' in golden and 'uniform token axis = "Z"' in golden


def test_config_is_checked():
    with pytest.raises(InputError, match="display"):
        UsdExportConfig(display="both")
    with pytest.raises(InputError, match="force_scale"):
        UsdExportConfig(force_scale=0)


# The command line -------------------------------------------------------------------------------

def test_cli_export_writes_usda(cli, sim_path, tmp_path):
    code, out, err = cli("export", sim_path, "-o", tmp_path / "s.usda", "--validate", "--display", "sim")
    assert code == 0, err
    stage = Usd.Stage.Open(str(tmp_path / "s.usda"))
    assert stage.GetPrimAtPath("/World").GetVariantSets().GetVariantSelection("display") == "sim"
    assert stage.GetRootLayer().customLayerData["remos_sim"]["export"]["verb"] == "export"
    code, _, err = cli("export", sim_path, "-o", tmp_path / "s.usda")
    assert code == 2 and err.startswith("error:") and "--overwrite" in err
    assert cli("export", sim_path, "-o", tmp_path / "s.usda", "--overwrite", "--quiet")[0] == 0


def test_cli_bad_inputs_get_one_error_line_and_no_output(cli, tmp_path, sim_path):
    motion = tmp_path / "motion.npz"
    with np.load(sim_path) as z:
        np.savez(motion, **{k: z[k] for k in z.files if k != "scene_mjcf"})
    broken = tmp_path / "broken.npz"
    with np.load(sim_path) as z:
        arrays = {k: z[k] for k in z.files}
    arrays["reactor_qpos"] = arrays["reactor_qpos"][:, :-3]
    np.savez(broken, **arrays)
    garbage = tmp_path / "garbage.npz"
    garbage.write_text("not a zip")
    for src, out, expect in ((motion, "a.usda", "scene_mjcf"), (broken, "b.usda", "nq"),
                             (garbage, "c.usda", "not a readable"), (tmp_path / "none.npz", "d.usda", "no such"),
                             (sim_path, "e.obj", "must end in")):
        code, _, err = cli("export", src, "-o", tmp_path / out)
        assert code == 2, err
        assert err.startswith("error:") and expect in err and err.count("\n") == 1 and "Traceback" not in err
        assert not (tmp_path / out).exists()
    code, _, err = cli("export", sim_path, "-o", tmp_path / "f.usda", "--ghost-opacity", "2")
    assert code == 2 and "ghost_opacity" in err


def test_build_stage_is_in_memory(scene):
    stage = build_stage(scene, config=UsdExportConfig(display="ghost"))
    assert stage.GetRootLayer().anonymous


# What animation tools read: materials on every gprim, near contacts apart, a UsdSkel rig ------------

def test_every_gprim_carries_its_persons_material(usdc):
    from pxr import UsdShade

    stage = Usd.Stage.Open(str(usdc))
    seen = {"Actor": 0, "Reactor": 0}
    for prim in stage.Traverse():
        if not prim.IsA(UsdGeom.Gprim):
            continue
        direct = UsdShade.MaterialBindingAPI(prim).GetDirectBinding().GetMaterialPath()
        assert not direct.isEmpty, f"{prim.GetPath()} has no material of its own"
        parts = str(prim.GetPath()).split("/")
        if parts[2] in seen and parts[3] == "Sim":
            assert direct == f"/World/Looks/{parts[2].lower()}"
            seen[parts[2]] += 1
        elif parts[2] in seen and parts[3] == "Ghost":
            assert direct == f"/World/Looks/{parts[2].lower()}_ghost"
    assert seen["Actor"] > 10 and seen["Reactor"] > 10


def test_near_contacts_have_their_own_prim_and_colour(sim_path, tmp_path):
    with np.load(sim_path) as z:
        arrays = {k: z[k] for k in z.files}
    C = len(arrays["contact_frame"])
    near = np.zeros(C, bool)
    near[::3] = True  # as issue 18's tracker writes: True = near (no overlap, no force)
    arrays["contact_near"] = near
    path = tmp_path / "SIM.npz"
    np.savez(path, **arrays)
    scene = load_sim(path)
    stage = build_stage(scene)
    c = scene.contacts
    near_pts = UsdGeom.Points(stage.GetPrimAtPath("/World/Contacts/Near")).GetPointsAttr()
    touch_pts = UsdGeom.Points(stage.GetPrimAtPath("/World/Contacts/Touch")).GetPointsAttr()
    ground = (c.part1 == "ground") | (c.part2 == "ground")
    for t in range(scene.num_frames):
        np.testing.assert_allclose(np.array(near_pts.Get(t)).reshape(-1, 3), c.pos_w[(c.frame == t) & c.near],
                                   atol=1e-6)
        np.testing.assert_allclose(np.array(touch_pts.Get(t)).reshape(-1, 3),
                                   c.pos_w[(c.frame == t) & ~c.near & ~ground], atol=1e-6)
    colours = {k: tuple(UsdGeom.Gprim(stage.GetPrimAtPath(f"/World/Contacts/{k}")).GetDisplayColorAttr().Get()[0])
               for k in ("Near", "Touch", "Ground")}
    assert len(set(colours.values())) == 3
    assert not stage.GetPrimAtPath("/World/Contacts/NearForce")  # near contacts carry no force
    # without the key, negative depth is a near contact
    del arrays["contact_near"]
    arrays["contact_depth"] = np.where(near, -0.01, np.abs(arrays["contact_depth"])).astype(np.float32)
    np.savez(path, **arrays)
    np.testing.assert_array_equal(load_sim(path).contacts.near, np.sort(arrays["contact_frame"], kind="stable") * 0 +
                                  near[np.argsort(arrays["contact_frame"], kind="stable")])


def test_usdskel_joints_follow_the_simulated_joints(scene, usdc):
    from pxr import UsdSkel

    stage = Usd.Stage.Open(str(usdc))
    cache = UsdSkel.Cache()
    for p in ("actor", "reactor"):
        root = UsdSkel.Root(stage.GetPrimAtPath(f"/World/{p.capitalize()}/Sim/Skel"))
        cache.Populate(root, Usd.PrimDefaultPredicate)
        skel = UsdSkel.Skeleton(stage.GetPrimAtPath(f"/World/{p.capitalize()}/Sim/Skel/Skeleton"))
        query = cache.GetSkelQuery(skel)
        assert list(skel.GetJointNamesAttr().Get()) == list(scene.clip.skeleton.joint_names)
        for t in range(scene.num_frames):
            world = query.ComputeJointWorldTransforms(UsdGeom.XformCache(t))
            pos = np.array([m.ExtractTranslation() for m in world])
            np.testing.assert_allclose(pos, scene.joints_sim(p)[t], atol=1e-5)


def test_metadata_names_no_absolute_path(sim_path, tmp_path):
    from remos_sim.nn.checkpoint import SHIPPED_CHECKPOINT
    from remos_sim.resources import portable_paths

    assert portable_paths({"c": str(SHIPPED_CHECKPOINT), "s": ["/data/elsewhere/18_01.bvh", "rel/x.bvh", 3]}) == {
        "c": "models/remos-synth", "s": ["18_01.bvh", "rel/x.bvh", 3]}
    with np.load(sim_path) as z:
        arrays = {k: z[k] for k in z.files}
    meta = json.loads(str(arrays["meta_json"]))
    meta["history"].append({"verb": "sample", "checkpoint": str(SHIPPED_CHECKPOINT),
                            "sources": [str(tmp_path / "actor.bvh")]})
    arrays["meta_json"] = np.asarray(json.dumps(meta))
    np.savez(tmp_path / "SIM.npz", **arrays)
    out = export_usd(load_sim(tmp_path / "SIM.npz"), tmp_path / "s.usda")
    text = out.read_text()
    assert str(tmp_path) not in text and str(SHIPPED_CHECKPOINT) not in text
    stage = Usd.Stage.Open(str(out))
    assert stage.GetRootLayer().customLayerData["remos_sim"]["checkpoint"] == "models/remos-synth"


def test_mesh_shapes_lie_on_mujocos_capsules(scene, usdc):
    """The default ``mesh`` variant: every capsule mesh vertex is on the capsule's surface (within
    float precision), placed by the same body transforms as the native shapes."""
    stage = Usd.Stage.Open(str(usdc))
    assert stage.GetPrimAtPath("/World").GetVariantSet("shapes").GetVariantSelection() == "mesh"
    xpos, xmat = geom_poses(scene.model, scene.qpos)
    ids = _geom_ids(scene.model)
    cache = UsdGeom.XformCache(Usd.TimeCode(3))
    meshes = 0
    for prim in Usd.PrimRange(stage.GetPrimAtPath("/World/Actor/Sim/Body")):
        name = prim.GetCustomDataByKey("mujoco:geom")
        if name is None:
            continue
        assert prim.IsA(UsdGeom.Mesh), prim.GetPath()
        g = ids[name]
        if scene.model.geom_type[g] != mujoco.mjtGeom.mjGEOM_CAPSULE:
            continue
        meshes += 1
        m = np.array(cache.GetLocalToWorldTransform(prim))
        pts = np.array(UsdGeom.Mesh(prim).GetPointsAttr().Get(), np.float64)
        world = pts @ m[:3, :3] + m[3, :3]
        r, h = scene.model.geom_size[g, :2]
        a = xpos[3, g] - h * xmat[3, g, :, 2]
        b = xpos[3, g] + h * xmat[3, g, :, 2]
        s = np.clip((world - a) @ (b - a) / max(np.dot(b - a, b - a), 1e-12), 0, 1)
        d = np.linalg.norm(world - (a + s[:, None] * (b - a)), axis=-1)
        np.testing.assert_allclose(d, r, atol=1e-5)
    assert meshes > 10


def test_local_poses_agree_with_scipy_in_float64(scene):
    """Gf's quaternion math (local_poses) against scipy's Rotation, at 1e-12."""
    from scipy.spatial.transform import Rotation

    from remos_sim.export.simdata import body_poses
    from remos_sim.export.usd import local_poses

    pos, quat = body_poses(scene.model, scene.qpos)
    parent = scene.model.body_parentid.copy()
    parent[0] = -1
    lpos, lquat = local_poses(scene.model, pos, quat, parent)
    has = parent >= 0
    pp = np.where(has, parent, 0)
    rp = Rotation.from_quat(quat[:, pp][..., [1, 2, 3, 0]].reshape(-1, 4))
    rb = Rotation.from_quat(quat[..., [1, 2, 3, 0]].reshape(-1, 4))
    want_q = (rp.inv() * rb).as_quat().reshape(quat.shape)[..., [3, 0, 1, 2]]
    want_p = rp.inv().apply((pos - pos[:, pp]).reshape(-1, 3)).reshape(pos.shape)
    want_q = np.where(has[None, :, None], want_q, quat)
    want_p = np.where(has[None, :, None], want_p, pos)
    want_q *= np.where(want_q[..., :1] < 0, -1.0, 1.0)
    np.testing.assert_allclose(lpos, want_p, atol=1e-12)
    np.testing.assert_allclose(lquat, want_q, atol=1e-12)
    assert np.all(lquat[..., 0] >= 0)


def test_a_bad_contact_near_is_one_error_line(cli, sim_path, tmp_path):
    with np.load(sim_path) as z:
        arrays = {k: z[k] for k in z.files}
    arrays["contact_near"] = np.zeros(len(arrays["contact_frame"]), np.int32)  # not booleans
    np.savez(tmp_path / "SIM.npz", **arrays)
    code, _, err = cli("export", tmp_path / "SIM.npz", "-o", tmp_path / "s.usda")
    assert code == 2 and err.startswith("error:") and "contact_near must be" in err and err.count("\n") == 1
    assert not (tmp_path / "s.usda").exists()
