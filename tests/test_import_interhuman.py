"""``remos-sim import interhuman``: InterGen's motions_processed layout, written here from the notes."""

from __future__ import annotations

import numpy as np
import pytest
from test_import_common import read_json, rigid_motion

from remos_sim.datasets.interhuman import actor_is_person2
from remos_sim.motion.clip import load_pair
from remos_sim.skeleton import SMPLH22


def _row(x: np.ndarray, seed: int) -> np.ndarray:
    """(T, 492) rows: 22 body joints, 40 placeholder hand joints, 51 x 6 rotations (noise)."""
    T = len(x)
    rng = np.random.default_rng(seed)
    hands = rng.normal(size=(T, 40 * 3))
    return np.concatenate([x.reshape(T, -1), hands, rng.normal(size=(T, 306))], axis=1).astype(np.float32)


def make_interhuman(root, ids=("1", "2", "3", "4", "7"), frames=40, splits=True):
    """A small InterHuman folder; returns {id: (person1, person2)} positions."""
    truth = {}
    for k, i in enumerate(ids):
        n = 10 if i == "7" else frames  # clip 7 is shorter than InterGen's 15 frames
        p1, _ = rigid_motion(SMPLH22, n, seed=10 * k)
        p2, _ = rigid_motion(SMPLH22, n, seed=10 * k + 1, x0=1.2)
        for person, x in (("person1", p1), ("person2", p2)):
            d = root / "motions_processed" / person
            d.mkdir(parents=True, exist_ok=True)
            np.save(d / f"{i}.npy", _row(x, k))
        truth[i] = (p1.astype(np.float32), p2.astype(np.float32))
    if splits:
        (root / "train.txt").write_text("1\n2\n7\n")
        (root / "val.txt").write_text("3\n")
        (root / "test.txt").write_text("4\n9\n")  # 9 has no motion file
        (root / "ignore_list.txt").write_text("2\n")
    return truth


def test_reads_positions_back_exactly_with_splits_and_skips(tmp_path, cli):
    truth = make_interhuman(tmp_path / "ih")
    out = tmp_path / "out"
    code, stdout, err = cli("import", "interhuman", tmp_path / "ih", "-o", out, "--actor", "person1")
    assert code == 0, err
    assert sorted(p.name for p in out.iterdir() if p.is_dir()) == ["test", "train", "val"]  # no staging left
    for i, split in (("1", "train"), ("3", "val"), ("4", "test")):
        c = load_pair(out / split / f"{i}.npz")
        assert c.skeleton.name == "smplh22" and c.body_only and c.fps == 30.0
        np.testing.assert_array_equal(c.actor, truth[i][0])  # float32 in, float32 out: exact
        np.testing.assert_array_equal(c.reactor, truth[i][1])
        rec = c.meta["history"][-1]
        assert rec["verb"] == "import" and rec["format"] == "interhuman"
    meta = read_json(out / "dataset.json")
    assert meta["splits"] == {"train": 1, "val": 1, "test": 1}
    assert meta["skeleton"] == "smplh22" and meta["fps"] == 30.0 and meta["body_only"] is True
    assert meta["source"]["format"] == "interhuman"
    reasons = {s["source"]: s["reason"] for s in meta["skipped"]}
    assert "ignore_list" in reasons["motions_processed/*/2.npy"]
    assert "fewer than 15" in reasons["motions_processed/*/7.npy"]
    assert "no motion file" in reasons["test.txt:9"]
    assert all(c["bone_dev_max"] < 1e-5 and c["up_axis"] == "+z" for c in meta["clips"])
    assert "imported 3 clips (120 frames)" in stdout and "skipped 3" in stdout


def test_random_actor_follows_the_seed_and_is_recorded(tmp_path, cli):
    ids = tuple(str(i) for i in range(1, 13))
    truth = make_interhuman(tmp_path / "ih", ids=ids, splits=False)
    out = tmp_path / "out"
    assert cli("import", "interhuman", tmp_path / "ih", "-o", out, "--seed", "5", "--quiet")[0] == 0
    meta = read_json(out / "dataset.json")
    assert meta["splits"] == {"all": 11}  # no split files -> all/ (clip 7 is too short)
    chosen = {c["name"]: c["actor"] for c in meta["clips"]}
    assert set(chosen.values()) == {"person1", "person2"}
    for i, who in chosen.items():
        assert (who == "person2") == actor_is_person2(i, rule="random", seed=5)
        c = load_pair(out / "all" / f"{i}.npz")
        np.testing.assert_array_equal(c.actor, truth[i][1 if who == "person2" else 0])


def test_existing_output_needs_overwrite(tmp_path, cli):
    make_interhuman(tmp_path / "ih")
    out = tmp_path / "out"
    assert cli("import", "interhuman", tmp_path / "ih", "-o", out)[0] == 0
    code, _, err = cli("import", "interhuman", tmp_path / "ih", "-o", out)
    assert code == 2 and err.startswith("error:") and "--overwrite" in err
    assert cli("import", "interhuman", tmp_path / "ih", "-o", out, "--overwrite")[0] == 0


@pytest.mark.parametrize("damage, words", [
    ("missing_person", "no person2/3.npy"),
    ("columns", "(T, 492)"),
    ("lengths", "the same number of frames"),
    ("nan", "NaN"),
])  # fmt: skip
def test_malformed_folder_one_error_line_exit_2_no_output(tmp_path, cli, damage, words):
    make_interhuman(tmp_path / "ih")
    d = tmp_path / "ih" / "motions_processed"
    if damage == "missing_person":
        (d / "person2" / "3.npy").unlink()
    elif damage == "columns":
        np.save(d / "person1" / "3.npy", np.zeros((40, 491), np.float32))
    elif damage == "lengths":
        np.save(d / "person1" / "3.npy", np.load(d / "person1" / "3.npy")[:30])
    else:
        x = np.load(d / "person2" / "4.npy")
        x[5, 7] = np.nan
        np.save(d / "person2" / "4.npy", x)
    out = tmp_path / "out"
    code, _, err = cli("import", "interhuman", tmp_path / "ih", "-o", out)
    assert code == 2
    assert err.count("\n") == 1 and err.startswith("error:") and words in err and "Traceback" not in err
    assert not any(out.rglob("*.npz")) and not (out / "dataset.json").exists()
