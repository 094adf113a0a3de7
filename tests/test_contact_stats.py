"""Honest contact statistics: MuJoCo contacts and near contacts kept apart, frame forces as substep means."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

mujoco = pytest.importorskip("mujoco")

from remos_sim.physics.contacts import ContactReader, ContactRecord, summarize_contacts  # noqa: E402

# Two persons' right palms overlapping by 1 cm, their left palms 5 mm apart (a near contact), a torso
# capsule of the actor moving onto the ground so that it lands during the frame read below. No gravity;
# the actor's bodies are free (MuJoCo does not collide two static bodies), the reactor's are fixed.
_SCENE = """
<mujoco>
  <option timestep="0.002" cone="pyramidal" gravity="0 0 0"/>
  <worldbody>
    <geom name="ground" type="plane" size="5 5 0.1"/>
    <body name="a_rp" pos="0 0 1"><freejoint/><geom name="a_rp" type="capsule" fromto="0 0 0 .1 0 0" size=".03"/></body>
    <body name="r_rp" pos="0 0 1.05"><geom name="r_rp" type="capsule" fromto="0 0 0 .1 0 0" size=".03"/></body>
    <body name="a_lp" pos="0 1 1"><freejoint/><geom name="a_lp" type="capsule" fromto="0 0 0 .1 0 0" size=".03"/></body>
    <body name="r_lp" pos="0 1 1.065"><geom name="r_lp" type="capsule" fromto="0 0 0 .1 0 0" size=".03"/></body>
    <body name="a_torso" pos="2 0 0.108">
      <freejoint/><geom name="a_torso" type="capsule" fromto="0 -0.1 0 0 0.1 0" size="0.1" mass="30"/>
    </body>
  </worldbody>
</mujoco>
"""
_PARTS = {"ground": "ground", "a_rp": "actor:right_palm", "r_rp": "reactor:right_palm",
          "a_lp": "actor:left_palm", "r_lp": "reactor:left_palm", "a_torso": "actor:spine2"}
_KINDS = {"a_rp": "hand", "r_rp": "hand", "a_lp": "hand", "r_lp": "hand", "a_torso": "torso"}


def _scene():
    m = mujoco.MjModel.from_xml_string(_SCENE)
    gid = {n: mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, n) for n in _PARTS}
    parts = {gid[n]: p for n, p in _PARTS.items()}
    kinds = {gid[n]: k for n, k in _KINDS.items()}
    near_pairs = np.array([[gid["a_rp"], gid["r_rp"]], [gid["a_lp"], gid["r_lp"]]])
    return m, gid, ContactReader(m, parts, kinds, near_pairs=near_pairs, near_margin=0.01)


def test_near_contact_is_never_counted_as_a_contact():
    m, _, reader = _scene()
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    rec = reader.read(d, 3)
    pairs = {f"{a}|{b}": (near, dep, f) for a, b, near, dep, f in zip(rec.part1, rec.part2, rec.near, rec.depth,
                                                                   rec.force, strict=True)}
    near, dep, f = pairs["actor:left_palm|reactor:left_palm"]
    assert near and dep == pytest.approx(-0.005, abs=1e-9) and f == 0.0
    near, dep, f = pairs["actor:right_palm|reactor:right_palm"]
    assert not near and dep == pytest.approx(0.01, abs=1e-9)
    # the SIM.npz keys carry the flag, and it survives the round trip; an old file (no flag) reads depth < 0
    arrays = rec.arrays()
    np.testing.assert_array_equal(arrays["contact_near"], rec.near)
    back = ContactRecord.from_arrays(arrays)
    np.testing.assert_array_equal(back.near, rec.near)
    old = {k: v for k, v in arrays.items() if k not in ("contact_near", "contact_force_max")}
    np.testing.assert_array_equal(ContactRecord.from_arrays(old).near, rec.depth < 0)
    # STATS: frame 3 has a MuJoCo hand contact; a frame with only the near one is counted apart
    only_near = rec.select(rec.near)
    both = ContactRecord.concat([rec, dataclasses.replace(only_near, frame=np.full(len(only_near), 5, np.int32))])
    s = summarize_contacts(both, num_frames=10, hand_names=["left_palm", "right_palm"])
    assert s["person_contact_frames"] == 1 and s["person_contact_share"] == pytest.approx(0.1)
    assert s["person_near_frames"] == 1 and s["person_near_share"] == pytest.approx(0.1)
    assert s["hands"]["frames"] == [3] and s["hands"]["near_frames"] == [5]
    assert s["hands"]["pairs"] == ["actor:right_palm|reactor:right_palm"]
    assert s["hands"]["near_pairs"] == ["actor:left_palm|reactor:left_palm"]
    assert s["num_near_contacts"] == 2 and s["num_contacts"] == len(rec) - 1
    assert "actor:left_palm|reactor:left_palm" not in s["pairs"]
    assert s["near"]["pairs"]["actor:left_palm|reactor:left_palm"]["frames"] == 2  # frames 3 and 5


def test_frame_force_is_the_substep_mean():
    """12 substeps in which the torso lands: the frame's force is the mean of mj_contactForce over them
    (0 before the landing), the max the largest substep total, both 1e-9 relative; not the last substep's."""
    m, gid, reader = _scene()
    d = mujoco.MjData(m)
    d.qvel[14] = -1.0  # the torso (the third free joint: qvel[12:18]) moves down at 1 m/s, 8 mm above the ground
    mujoco.mj_forward(m, d)
    ref = mujoco.MjData(m)
    ref.qpos[:], ref.qvel[:] = d.qpos, d.qvel
    mujoco.mj_forward(m, ref)
    pair = (gid["ground"], gid["a_torso"])
    totals, f6 = [], np.zeros(6)
    for _ in range(12):
        mujoco.mj_step(m, d)
        reader.accumulate(d)
        mujoco.mj_step(m, ref)  # the reference: one substep at a time, summing this pair's contacts by hand
        total = 0.0
        for i in range(ref.ncon):
            if set(ref.contact.geom[i]) == set(pair):
                mujoco.mj_contactForce(m, ref, i, f6)
                total += f6[0]
        totals.append(total)
    totals = np.asarray(totals)
    assert totals[0] == 0.0 and totals[-1] > 0.0 and np.ptp(totals[totals > 0]) > 1.0  # lands during the frame
    rec = reader.read(d, 1)
    sel = (rec.part1 == "actor:spine2") & (rec.part2 == "ground")
    assert sel.any() and not rec.near[sel].any()
    assert rec.force[sel].sum() == pytest.approx(totals.mean(), rel=1e-9)
    assert rec.force_max[sel].sum() == pytest.approx(totals.max(), rel=1e-9)
    assert abs(rec.force[sel].sum() - totals[-1]) > 1.0
    # the next frame starts afresh
    mujoco.mj_step(m, d)
    reader.accumulate(d)
    again = reader.read(d, 2)
    assert (again.frame == 2).all() and len(again) == len(rec)
