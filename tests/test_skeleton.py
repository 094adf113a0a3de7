"""Skeletons: the canonical smplh52, CMU's 31 joints, generic skeletons from names, joint maps."""

import numpy as np
import pytest

from remos_sim.errors import SkeletonError
from remos_sim.skeleton import (
    CMU31,
    CMU31_TO_SMPLH22,
    SMPLH22,
    SMPLH52,
    Skeleton,
    get_skeleton,
    joint_map,
    resolve_skeleton,
)


def test_smplh52_layout_matches_spec():
    s = SMPLH52
    assert s.num_joints == 52 and len(s.body_indices) == 22 and len(s.hand_indices) == 30
    assert s.joint_names[:3] == ("pelvis", "left_hip", "right_hip")
    assert s.joint_names[22:25] == ("left_index1", "left_index2", "left_index3")
    assert s.joint_names[34:37] == ("left_thumb1", "left_thumb2", "left_thumb3")
    assert s.joint_names[37] == "right_index1"
    assert [s.joint_names[i] for i in s.wrists] == ["left_wrist", "right_wrist"]
    assert [s.joint_names[i] for i in s.ankles] == ["left_ankle", "right_ankle"]
    assert [s.joint_names[i] for i in s.toes] == ["left_foot", "right_foot"]
    # every finger chain hangs from its own wrist
    assert s.parents[s.index("left_index1")] == s.index("left_wrist")
    assert s.parents[s.index("right_thumb3")] == s.index("right_thumb2")
    assert (s.hand_side == np.repeat([0, 1], 15)).all()


def test_mirror_maps_left_to_right_and_is_an_involution():
    for s in (SMPLH52, CMU31, SMPLH22):
        m = np.asarray(s.mirror)
        assert (m[m] == np.arange(s.num_joints)).all()
    assert SMPLH52.joint_names[SMPLH52.mirror[SMPLH52.index("left_pinky2")]] == "right_pinky2"
    assert CMU31.joint_names[CMU31.mirror[CMU31.index("LThumb")]] == "RThumb"
    assert CMU31.joint_names[CMU31.mirror[CMU31.index("LHipJoint")]] == "RHipJoint"
    assert CMU31.mirror[CMU31.index("LowerBack")] == CMU31.index("LowerBack")


def test_cmu31_partition_and_bones():
    s = CMU31
    assert [s.joint_names[i] for i in s.wrists] == ["LeftHand", "RightHand"]
    assert [s.joint_names[i] for i in s.ankles] == ["LeftFoot", "RightFoot"]
    assert [s.joint_names[i] for i in s.toes] == ["LeftToeBase", "RightToeBase"]
    hands = {s.joint_names[i] for i in s.hand_indices}
    assert hands == {"LeftFingerBase", "LeftHandIndex1", "LThumb", "RightFingerBase", "RightHandIndex1", "RThumb"}
    assert len(s.bones) == 30 and all(p < c for p, c in s.bones)


def test_cmu_joint_map_onto_smplh22():
    idx = joint_map(CMU31, SMPLH22, CMU31_TO_SMPLH22)
    assert idx.shape == (22,)
    assert CMU31.joint_names[idx[SMPLH22.index("left_wrist")]] == "LeftHand"
    assert CMU31.joint_names[idx[SMPLH22.index("right_foot")]] == "RightToeBase"
    # the map respects the tree: each smplh22 joint's parent maps to an ancestor of its CMU joint
    for j, p in enumerate(SMPLH22.parents):
        if p < 0:
            continue
        a = CMU31.parents[idx[j]]
        ancestors = set()
        while a >= 0:
            ancestors.add(a)
            a = CMU31.parents[a]
        assert idx[p] in ancestors, SMPLH22.joint_names[j]


def test_generic_skeleton_from_names():
    names = ["root", "l_hip", "l_knee", "l_ankle", "l_toe", "r_hip", "r_knee", "r_ankle", "r_toe",
             "chest", "l_wrist", "l_finger", "r_wrist", "r_finger"]  # fmt: skip
    parents = [-1, 0, 1, 2, 3, 0, 5, 6, 7, 0, 9, 10, 9, 12]
    s = Skeleton.from_names("custom", names, parents)
    assert s.wrists == (10, 12) and s.ankles == (3, 7) and s.toes == (4, 8)
    assert [s.joint_names[i] for i in s.hand_indices] == ["l_finger", "r_finger"]
    assert s.joint_names[s.mirror[s.index("l_knee")]] == "r_knee"


@pytest.mark.parametrize(
    "names, parents, message",
    [
        (["a", "a"], [-1, 0], "duplicate"),
        (["a", "b"], [-1, 1], "parents must precede"),
        (["a", "b"], [0, -1], "only root"),
        (["root", "x"], [-1, 0], "cannot find the left wrist"),
    ],
)
def test_bad_skeletons_are_rejected_with_a_reason(names, parents, message):
    with pytest.raises(SkeletonError, match=message):
        Skeleton.from_names("bad", names, parents)


def test_resolve_checks_known_skeletons():
    assert resolve_skeleton("smplh52", SMPLH52.joint_names, SMPLH52.parents) is SMPLH52
    names = list(SMPLH52.joint_names)
    names[5] = "knee"
    with pytest.raises(SkeletonError, match="joint 5 should be 'right_knee', found 'knee'"):
        resolve_skeleton("smplh52", names, SMPLH52.parents)
    with pytest.raises(SkeletonError, match="known:"):
        get_skeleton("nope")
