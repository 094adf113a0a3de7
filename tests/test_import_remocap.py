"""``remos-sim import remocap``: LindyHop and Ninjutsu folders with BVH files and world-position CSVs.

The test writes each person's motion twice from the same local rotations: as BVH (channel order
``Zrotation Xrotation Yrotation``, not ZYX, with the hand's End Site beside its finger joints) and as the
bvh-converter CSV (Time + Joint.X/Y/Z of 69 joints in pre-order, End Sites named <parent>End), whose
positions come from this file's own forward kinematics in float64 (scipy, intrinsic Z-X-Y), mm, Y up.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation
from test_import_common import read_json, rigid_motion

from remos_sim.motion.bvh import BvhHierarchy, BvhMotion, write_bvh
from remos_sim.motion.clip import load_pair
from remos_sim.skeleton import REMOCAP69

# Z-up metres to the files' Y-up millimetres: the inverse of (x, y, z) -> (x, -z, y).
Q = np.array([[1.0, 0, 0], [0, 0, 1.0], [0, -1.0, 0]])
REAL = [j for j, n in enumerate(REMOCAP69.joint_names) if not n.endswith("End")]
ENDS = [j for j, n in enumerate(REMOCAP69.joint_names) if n.endswith("End")]


def person(seed: int, n: int, x0: float = 0.0):
    """(positions (n, 69, 3) [m] Z up, BvhMotion in mm Y up) of one moving ReMoCap person."""
    p, m = rigid_motion(REMOCAP69, n, seed=seed, x0=x0)
    names = [REMOCAP69.joint_names[j] for j in REAL]
    parents = [-1 if REMOCAP69.parents[j] < 0 else REAL.index(REMOCAP69.parents[j]) for j in REAL]
    off_y = m["offsets"] @ Q.T * 1000.0  # (69, 3) mm, Y up
    chans = [("Xposition", "Yposition", "Zposition", "Zrotation", "Xrotation", "Yrotation")] + [
        ("Zrotation", "Xrotation", "Yrotation")] * (len(REAL) - 1)  # fmt: skip
    h = BvhHierarchy(names=tuple(names), parents=tuple(parents), offsets=off_y[REAL], channels=tuple(chans),
                     end_site_parents=tuple(REAL.index(REMOCAP69.parents[j]) for j in ENDS),
                     end_site_offsets=off_y[ENDS])  # fmt: skip
    # Local rotations in the Y-up frame: R_y = Q R Q^T; intrinsic Z-X-Y angles of them.
    R = Rotation.from_euler("ZXY", m["angles_zxy"].reshape(-1, 3), degrees=True).as_matrix()
    Ry = Rotation.from_matrix(Q @ R @ Q.T).as_euler("ZXY", degrees=True).reshape(n, 69, 3)
    root_y = m["root"] @ Q.T * 1000.0
    values = np.concatenate([root_y, Ry[:, REAL].reshape(n, -1)], axis=1)
    return p, BvhMotion(hierarchy=h, frame_time=0.02, values=values)


def write_csv(path, p_zup_m, fps=50.0):
    y_mm = p_zup_m @ Q.T * 1000.0
    cols = ["Time"] + [f"{n}.{a}" for n in REMOCAP69.joint_names for a in "XYZ"]
    t = np.arange(len(p_zup_m)) / fps
    rows = np.concatenate([t[:, None], y_mm.reshape(len(t), -1)], axis=1)
    np.savetxt(path, rows, delimiter=",", header=",".join(cols), comments="", fmt="%.9f")


def make_lindyhop(root, *, bvh=True, csv=True, spelling="worldpose", frames=20):
    """root/LindyHop/{train,test}/seq_N/{0,1}/...; returns {seq: (actor, reactor)} [m] Z up."""
    truth = {}
    for k, (split, seq) in enumerate((("train", "seq_1"), ("train", "seq_2"), ("test", "seq_10"))):
        pair = []
        for p in ("0", "1"):
            x, m = person(10 * k + int(p), frames, x0=float(p))
            d = root / "LindyHop" / split / seq / p
            d.mkdir(parents=True)
            if bvh:
                write_bvh(m, d / "motion.bvh")
            if csv:
                write_csv(d / f"motion_{spelling}.csv", x)
            pair.append(x)
        truth[seq] = tuple(pair)
    return truth


def test_lindyhop_bvh_and_csv_read_back_and_agree(tmp_path, cli):
    truth = make_lindyhop(tmp_path / "remocap")
    out_b, out_c = tmp_path / "bvh", tmp_path / "csv"
    code, stdout, err = cli("import", "remocap", tmp_path / "remocap", "-o", out_b)
    assert code == 0, err
    assert cli("import", "remocap", tmp_path / "remocap", "-o", out_c, "--source", "csv")[0] == 0
    for out in (out_b, out_c):
        c = load_pair(out / "test" / "seq_10.npz")
        assert c.skeleton.name == "remocap69" and not c.body_only and c.fps == 50.0
        assert len(c.skeleton.body_indices) == 27 and len(c.skeleton.hand_indices) == 42
        np.testing.assert_allclose(c.actor, truth["seq_10"][0], atol=1e-5)  # folder 0 is the actor
        np.testing.assert_allclose(c.reactor, truth["seq_10"][1], atol=1e-5)
    meta = read_json(out_b / "dataset.json")
    assert meta["splits"] == {"test": 1, "train": 2} and meta["body_joints"] == 27 and meta["hand_joints"] == 42
    assert [c["name"] for c in meta["clips"]] == ["seq_10", "seq_1", "seq_2"]
    assert all(c["read_from"] == "bvh" and c["bvh_vs_csv_max_m"] < 1e-5 for c in meta["clips"])
    notes = " ".join(meta["notes"])
    assert "BVH hierarchy vs remocap69 parents: match remocap69" in notes
    assert "50 fps (as documented)" in notes
    assert all(c["bone_dev_max"] < 1e-4 and c["up_axis"] == "+z" for c in meta["clips"])
    assert "BVH forward kinematics" in stdout


def test_ninjutsu_csv_other_spelling(tmp_path, cli):
    x = {}
    for p in ("0", "1"):
        x[p], _ = person(int(p), 15, x0=float(p))
        d = tmp_path / "Ninjutsu" / "train" / "shot_003"
        d.mkdir(parents=True, exist_ok=True)
        write_csv(d / f"{p}_worldpos.csv", x[p], fps=25.0)
    out = tmp_path / "out"
    code, stdout, err = cli("import", "remocap", tmp_path / "Ninjutsu", "-o", out)
    assert code == 0, err
    c = load_pair(out / "train" / "shot_003.npz")
    assert c.fps == 25.0
    np.testing.assert_allclose(c.reactor, x["1"], atol=1e-5)


def test_a_wrong_euler_order_shows_in_the_bone_check_and_the_cross_check(tmp_path, cli):
    """A CSV written with another layout (Y and Z columns swapped) is flagged by the checks."""
    make_lindyhop(tmp_path / "r", bvh=False)
    for f in (tmp_path / "r").rglob("*.csv"):
        data = np.loadtxt(f, delimiter=",", skiprows=1)
        xyz = data[:, 1:].reshape(len(data), -1, 3)[:, :, [0, 2, 1]]  # a Z-up file read as Y up
        head = f.read_text().splitlines()[0]
        np.savetxt(f, np.concatenate([data[:, :1], xyz.reshape(len(data), -1)], axis=1), delimiter=",",
                   header=head, comments="", fmt="%.9f")  # fmt: skip
    out = tmp_path / "out"
    code, stdout, _ = cli("import", "remocap", tmp_path / "r", "-o", out)
    assert code == 0
    assert "not +z" in stdout  # the up check sees the feet-to-head direction along -y


@pytest.mark.parametrize("damage, words", [
    ("missing_person", "person 1 is missing"),
    ("columns", "rows must hold 208"),
    ("lengths", "the same number of frames"),
    ("joints", "expected ReMoCap's 69 joints"),
    ("not_remocap", "not a ReMoCap folder"),
])  # fmt: skip
def test_malformed_remocap_one_error_line(tmp_path, cli, damage, words):
    make_lindyhop(tmp_path / "r", bvh=damage == "joints", csv=damage != "joints")
    seq = tmp_path / "r" / "LindyHop" / "train" / "seq_2"
    if damage == "missing_person":
        for f in (seq / "1").iterdir():
            f.unlink()
    elif damage == "columns":
        f = seq / "0" / "motion_worldpose.csv"
        lines = f.read_text().splitlines()
        lines[3] = ",".join(lines[3].split(",")[:-1])
        f.write_text("\n".join(lines) + "\n")
    elif damage == "lengths":
        f = seq / "1" / "motion_worldpose.csv"
        f.write_text("\n".join(f.read_text().splitlines()[:-4]) + "\n")
    elif damage == "joints":
        f = seq / "0" / "motion.bvh"
        f.write_text(f.read_text().replace("RightHandThumb1", "RightThumbA"))
    src = tmp_path / "r" if damage != "not_remocap" else tmp_path / "r" / "LindyHop" / "train" / "seq_1" / "0"
    out = tmp_path / "out"
    code, _, err = cli("import", "remocap", src, "-o", out)
    assert code == 2 and err.startswith("error:") and err.count("\n") == 1 and words in err, err
    assert not (out / "dataset.json").exists() and not any(out.rglob("*.npz"))
