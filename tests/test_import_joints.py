"""``remos-sim import joints``: plain npz/npy joint arrays, units, up axis and skeleton choice."""

from __future__ import annotations

import numpy as np
import pytest
from test_import_common import read_json, rigid_motion

from remos_sim.motion.clip import load_pair
from remos_sim.skeleton import CMU31, SMPLH22


def _y_up_cm(x):
    """Z-up metres to Y-up centimetres (the inverse of (x, y, z) -> (x, -z, y))."""
    return np.stack([x[..., 0], x[..., 2], -x[..., 1]], axis=-1) * 100.0


def test_smpl_names_in_another_order_and_spelling_map_onto_smplh22(tmp_path, cli):
    a, _ = rigid_motion(SMPLH22, 25, seed=1)
    r, _ = rigid_motion(SMPLH22, 25, seed=2, x0=1.0)
    perm = np.random.default_rng(0).permutation(22)
    spelled = [n.replace("left_", "L_").replace("right_", "R_").title() for n in SMPLH22.joint_names]
    names = np.asarray(spelled)[perm]
    src = tmp_path / "split_src"
    for split in ("train", "test"):
        (src / split).mkdir(parents=True)
        np.savez(src / split / f"{split}_clip.npz", pos_a=_y_up_cm(a)[:, perm], pos_b=_y_up_cm(r)[:, perm],
                 names=names, fps=np.float32(60))  # fmt: skip
    out = tmp_path / "out"
    code, stdout, err = cli("import", "joints", src, "-o", out, "--actor-key", "pos_a", "--reactor-key", "pos_b",
                            "--names-key", "names", "--units", "cm", "--up", "y")  # fmt: skip
    assert code == 0, err
    c = load_pair(out / "train" / "train_clip.npz")
    assert c.skeleton.name == "smplh22" and c.fps == 60.0 and c.body_only
    np.testing.assert_allclose(c.actor, a, atol=2e-6)
    np.testing.assert_allclose(c.reactor, r, atol=2e-6)
    meta = read_json(out / "dataset.json")
    assert meta["splits"] == {"test": 1, "train": 1} and meta["clips"][0]["up_axis"] == "+z"
    assert "the joint names are SMPL's" in stdout


def test_generic_skeleton_from_names_and_parents(tmp_path, cli):
    a, _ = rigid_motion(CMU31, 20, seed=3)
    r, _ = rigid_motion(CMU31, 20, seed=4, x0=1.0)
    f = tmp_path / "pair.npz"
    np.savez(f, actor=a * 1000, reactor=r * 1000, joint_names=np.asarray(CMU31.joint_names),
             parents=CMU31.parents_array)  # fmt: skip
    out = tmp_path / "out"
    assert cli("import", "joints", f, "-o", out, "--units", "mm", "--fps", "120")[0] == 0
    c = load_pair(out / "all" / "pair.npz")
    assert c.skeleton.name == "joints31" and c.skeleton.joint_names == CMU31.joint_names
    assert c.skeleton.wrists == CMU31.wrists and not c.body_only  # CMU31 has finger joints
    np.testing.assert_allclose(c.actor, a, atol=1e-6)
    assert c.fps == 120.0


def test_npy_pair_with_a_named_skeleton(tmp_path, cli):
    a, _ = rigid_motion(SMPLH22, 12, seed=5)
    r, _ = rigid_motion(SMPLH22, 12, seed=6)
    np.save(tmp_path / "x.npy", np.stack([a, r]).astype(np.float32))
    out = tmp_path / "out"
    assert cli("import", "joints", tmp_path / "x.npy", "-o", out, "--skeleton", "smplh22", "--fps", "30")[0] == 0
    c = load_pair(out / "all" / "x.npz")
    np.testing.assert_array_equal(c.reactor, r.astype(np.float32))


@pytest.mark.parametrize("case, words", [
    ("no_parents", "needs parents"),
    ("shape", "same frames and joints"),
    ("nan", "NaN"),
    ("no_fps", "no frame rate"),
    ("key", "no array 'actor'"),
])  # fmt: skip
def test_bad_joint_files_one_error_line(tmp_path, cli, case, words):
    a, _ = rigid_motion(CMU31, 10, seed=7)
    arrays = {"actor": a, "reactor": a + 1, "joint_names": np.asarray(CMU31.joint_names), "fps": np.float32(30)}
    if case != "no_parents":
        arrays["parents"] = CMU31.parents_array
    if case == "shape":
        arrays["reactor"] = a[:8]
    if case == "nan":
        arrays["reactor"] = a.copy()
        arrays["reactor"][4, 2, 1] = np.nan
    if case == "no_fps":
        del arrays["fps"]
    if case == "key":
        arrays["pos"] = arrays.pop("actor")
    np.savez(tmp_path / "p.npz", **arrays)
    out = tmp_path / "out"
    code, _, err = cli("import", "joints", tmp_path / "p.npz", "-o", out)
    assert code == 2 and err.startswith("error:") and err.count("\n") == 1 and words in err, err
    assert not out.exists() or not any(out.rglob("*.npz"))
