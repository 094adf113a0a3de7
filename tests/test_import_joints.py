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


def _folder_of_clips(src, n, frames=20):
    src.mkdir()
    for i in range(n):
        a, _ = rigid_motion(SMPLH22, frames, seed=10 + i)
        r, _ = rigid_motion(SMPLH22, frames, seed=50 + i, x0=1.0)
        np.savez(src / f"clip{i:02d}.npz", actor=a, reactor=r, joint_names=np.asarray(SMPLH22.joint_names))


def _splits(out):
    return {p.stem: p.parent.name for p in sorted(out.glob("*/*.npz"))}


def test_split_by_clip_seeded_reported_and_trains(tmp_path, cli):
    src = tmp_path / "mine"
    _folder_of_clips(src, 10)
    code, stdout, err = cli("import", "joints", src, "-o", tmp_path / "a", "--fps", "20", "--split", "80/10/10",
                            "--split-seed", "3")  # fmt: skip
    assert code == 0, err
    assert "splits: by clip, seed 3: 80/10/10 of 10 clips -> train 8, val 1, test 1" in stdout
    a = _splits(tmp_path / "a")
    assert sorted(a) == [f"clip{i:02d}" for i in range(10)]  # every clip once, whole
    assert sorted(a.values()) == ["test"] + ["train"] * 8 + ["val"]
    assert read_json(tmp_path / "a" / "dataset.json")["splits"] == {"train": 8, "val": 1, "test": 1}
    # the same seed gives the same splits; the seed matters
    assert cli("import", "joints", src, "-o", tmp_path / "b", "--fps", "20", "--split", "80/10/10",
               "--split-seed", "3")[0] == 0  # fmt: skip
    assert _splits(tmp_path / "b") == a
    others = []
    for seed in ("4", "5"):
        assert cli("import", "joints", src, "-o", tmp_path / f"s{seed}", "--fps", "20", "--split", "80/10/10",
                   "--split-seed", seed)[0] == 0  # fmt: skip
        others.append(_splits(tmp_path / f"s{seed}"))
    assert any(o != a for o in others)
    # the imported data trains
    code, stdout, err = cli("train", "--data", tmp_path / "a", "-o", tmp_path / "run", "--max-steps", "2",
                            "--d-model", "16", "--layers", "1", "--heads", "2", "--batch-size", "4", "--window",
                            "10", "--stride", "10", "--quiet")  # fmt: skip
    assert code == 0, err
    assert (tmp_path / "run" / "checkpoints" / "step_000002").is_dir()


def test_train_on_an_unsplit_import_says_how_to_split(tmp_path, cli):
    src = tmp_path / "mine"
    _folder_of_clips(src, 3)
    code, stdout, _ = cli("import", "joints", src, "-o", tmp_path / "d", "--fps", "20")
    assert code == 0 and "splits: no split: 'all'" in stdout
    code, _, err = cli("train", "--data", tmp_path / "d", "-o", tmp_path / "run", "--max-steps", "1")
    assert code == 2 and err.startswith("error:") and err.count("\n") == 1
    assert "no split 'train'" in err and "--split 80/10/10" in err
    assert not (tmp_path / "run").exists()


@pytest.mark.parametrize("text", ["80/20", "80/10/5", "0/50/50", "a/b/c", "90/20/-10"])
def test_bad_split_is_one_error_line(tmp_path, cli, text):
    src = tmp_path / "mine"
    _folder_of_clips(src, 2, frames=5)
    code, _, err = cli("import", "joints", src, "-o", tmp_path / "d", "--split", text, "--fps", "20")
    assert code == 2 and err.startswith("error:") and err.count("\n") == 1 and "TRAIN/VAL/TEST" in err, err
    assert not (tmp_path / "d").exists()


@pytest.mark.parametrize("n, percent, expected", [
    (10, (80, 10, 10), (8, 1, 1)),
    (3, (80, 10, 10), (3, 0, 0)),   # 2.4/0.3/0.3: the largest remainder is train's
    (7, (70, 15, 15), (5, 1, 1)),   # 4.9/1.05/1.05 -> 4/1/1 + train's 0.9
    (1, (0 + 1, 49, 50), (1, 0, 0)),  # at least one training clip
    (2, (50, 50, 0), (1, 1, 0)),
])
def test_split_counts_round_by_largest_remainder(n, percent, expected):
    from remos_sim.datasets.split import SplitConfig, split_counts

    cfg = SplitConfig(train=percent[0], val=percent[1], test=percent[2])
    assert tuple(split_counts(n, cfg).values()) == expected
