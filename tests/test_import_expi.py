"""``remos-sim import expi``: mocap_cleaned.tsv files in ExPI's acro1/acro2 layout, written from the notes."""

from __future__ import annotations

import numpy as np
import pytest
from test_import_common import read_json, rigid_motion

from remos_sim.motion.clip import load_pair
from remos_sim.skeleton import EXPI16, EXPI18, EXPI_FILE_JOINTS

# acro1 and acro2 share a-frame and toss-out; big-ben is acro1's only, ninja-kick acro2's only.
SEQUENCES = {"acro1": ("a-frame1", "toss-out1", "big-ben1"), "acro2": ("a-frame1", "toss-out2", "ninja-kick1")}


def _write_tsv(path, leader_mm, follower_mm):
    """Columns in file order: 18 leader joints then 18 follower joints, x, y, z each [mm]."""
    cols = [f"{p}-{n}.{a}" for p in "mf" for n in EXPI_FILE_JOINTS for a in "xyz"]
    T = len(leader_mm)
    rows = np.concatenate([leader_mm.reshape(T, -1), follower_mm.reshape(T, -1)], axis=1)
    lines = [",".join(cols)] + [",".join("" if np.isnan(v) else f"{v:.6f}" for v in r) for r in rows]
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(lines) + "\n")


def make_expi(root, frames=30, nan_in=None):
    """A small ExPI folder; returns {clip name: (leader, follower)} (T, 18, 3) [m] in EXPI18 order."""
    to_file = [EXPI18.joint_names.index(n) for n in EXPI_FILE_JOINTS]
    truth = {}
    k = 0
    for acro, seqs in SEQUENCES.items():
        for seq in seqs:
            lead, _ = rigid_motion(EXPI18, frames, seed=k)
            fol, _ = rigid_motion(EXPI18, frames, seed=k + 100, x0=0.8)
            lead_mm, fol_mm = np.round(lead * 1000, 6)[:, to_file], np.round(fol * 1000, 6)[:, to_file]
            if nan_in == f"{acro}_{seq}":
                fol_mm[3:5, EXPI_FILE_JOINTS.index("lwrist")] = np.nan  # two frames lose a marker
                lead_mm[10, EXPI_FILE_JOINTS.index("lhead")] = np.nan  # a dropped joint only: frame kept
            _write_tsv(root / acro / seq / "mocap_cleaned.tsv", lead_mm, fol_mm)
            truth[f"{acro}_{seq}"] = (lead_mm[:, np.argsort(to_file)] / 1000, fol_mm[:, np.argsort(to_file)] / 1000)
            k += 1
    return truth


def test_common_action_protocol_reads_back_16_joints(tmp_path, cli):
    truth = make_expi(tmp_path / "expi")
    out = tmp_path / "out"
    code, stdout, err = cli("import", "expi", tmp_path / "expi", "-o", out)
    assert code == 0, err
    meta = read_json(out / "dataset.json")
    assert meta["splits"] == {"test": 2, "train": 2} or meta["splits"] == {"train": 2, "test": 2}
    assert {c["name"]: c["split"] for c in meta["clips"]} == {
        "acro1_a-frame1": "test", "acro1_toss-out1": "test", "acro2_a-frame1": "train", "acro2_toss-out2": "train",
    }  # fmt: skip
    assert len(meta["skipped"]) == 2 and all("common-action" in s["reason"] for s in meta["skipped"])
    keep = [EXPI18.joint_names.index(n) for n in EXPI16.joint_names]
    c = load_pair(out / "train" / "acro2_a-frame1.npz")
    assert c.skeleton.name == "expi16" and c.body_only and c.fps == 25.0
    lead, fol = truth["acro2_a-frame1"]
    np.testing.assert_allclose(c.actor, lead[:, keep], atol=1e-6)  # the leader is the actor
    np.testing.assert_allclose(c.reactor, fol[:, keep], atol=1e-6)
    assert "header joint names vs documented order: matches" in " ".join(meta["notes"])
    assert all(c["up_axis"] == "+z" and c["bone_dev_max"] < 1e-4 for c in meta["clips"])
    assert "a-frame, toss-out" in stdout


def test_nan_frames_are_dropped_and_counted(tmp_path, cli):
    truth = make_expi(tmp_path / "expi", nan_in="acro1_big-ben1")
    out = tmp_path / "out"
    code, stdout, err = cli("import", "expi", tmp_path / "expi", "-o", out, "--protocol", "none", "--joints", "18")
    assert code == 0, err
    meta = read_json(out / "dataset.json")
    assert meta["splits"] == {"all": 6} and meta["skeleton"] == "expi18"
    rec = next(c for c in meta["clips"] if c["name"] == "acro1_big-ben1")
    # 18 joints: the lhead NaN of frame 10 drops that frame too.
    assert rec["nan_frames_dropped"] == 3 and rec["frames"] == 27 and rec["nan_gaps_inside"] == 2
    c = load_pair(out / "all" / "acro1_big-ben1.npz")
    keep = np.setdiff1d(np.arange(30), [3, 4, 10])
    np.testing.assert_allclose(c.reactor, truth["acro1_big-ben1"][1][keep], atol=1e-6)
    assert "3 dropped in 1 sequences" in stdout


def test_nan_in_a_dropped_joint_keeps_the_frame(tmp_path, cli):
    make_expi(tmp_path / "expi", nan_in="acro1_big-ben1")
    out = tmp_path / "out"
    assert cli("import", "expi", tmp_path / "expi", "-o", out, "--protocol", "unseen")[0] == 0
    meta = read_json(out / "dataset.json")
    assert meta["splits"] == {"test": 2, "train": 4}
    rec = next(c for c in meta["clips"] if c["name"] == "acro1_big-ben1")
    assert rec["split"] == "test" and rec["nan_frames_dropped"] == 2 and rec["frames"] == 28


@pytest.mark.parametrize("damage, words", [("columns", "expected 108"), ("header", "expected 108"),
                                           ("text", "not a number"), ("empty", "no acro")])  # fmt: skip
def test_malformed_expi_one_error_line(tmp_path, cli, damage, words):
    make_expi(tmp_path / "expi")
    f = tmp_path / "expi" / "acro1" / "a-frame1" / "mocap_cleaned.tsv"
    lines = f.read_text().splitlines()
    if damage == "columns":
        lines[4] = ",".join(lines[4].split(",")[:-3])
    elif damage == "header":
        lines[0] = ",".join(lines[0].split(",")[:105])
    elif damage == "text":
        lines[2] = lines[2].replace(lines[2].split(",")[7], "abc", 1)
    else:
        for p in (tmp_path / "expi").rglob("*.tsv"):
            p.unlink()
    if damage != "empty":
        f.write_text("\n".join(lines) + "\n")
    out = tmp_path / "out"
    code, _, err = cli("import", "expi", tmp_path / "expi", "-o", out)
    assert code == 2 and err.startswith("error:") and err.count("\n") == 1 and words in err, err
    assert not (out / "dataset.json").exists() and not any(out.rglob("*.npz"))
