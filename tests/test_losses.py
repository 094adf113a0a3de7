"""Each loss of Eq. 8-10 / App. A against a small example computed by hand (float64, tolerance 1e-12)."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from remos_sim.skeleton import SMPLH52, Skeleton
from remos_sim.train import losses as L

TOL = 1e-12


def _t(x) -> torch.Tensor:
    return torch.tensor(x, dtype=torch.float64)


def test_reconstruction_is_mean_squared_joint_error():
    target = torch.zeros(1, 2, 2, 3, dtype=torch.float64)
    pred = target.clone()
    pred[0, 0, 0] = _t([3.0, 4.0, 0.0])  # squared error 25 at one of 4 joints
    assert L.reconstruction_loss(pred, target).item() == pytest.approx(25.0 / 4, abs=TOL)


def test_reaction_loss_eq9_hand_example():
    # One frame, two joints. Actor at the origin; ground-truth reactor joints at distance 1 and 2,
    # synthesized ones at distance 1.5 and 2 -> only joint 0 contributes: exp(-1) * 0.5, mean over 2.
    actor = torch.zeros(1, 1, 2, 3, dtype=torch.float64)
    target = _t([[[[1.0, 0, 0], [0, 2.0, 0]]]])
    pred = _t([[[[0, 0, 1.5], [0, -2.0, 0]]]])
    expect = math.exp(-1.0) * 0.5 / 2
    assert L.reaction_loss(pred, target, actor).item() == pytest.approx(expect, abs=TOL)


def test_reaction_loss_weights_near_joints_more():
    actor = torch.zeros(1, 1, 1, 3, dtype=torch.float64)
    near = L.reaction_loss(_t([[[[0.3, 0, 0]]]]), _t([[[[0.2, 0, 0]]]]), actor)
    far = L.reaction_loss(_t([[[[2.1, 0, 0]]]]), _t([[[[2.0, 0, 0]]]]), actor)
    assert near.item() == pytest.approx(math.exp(-0.2) * 0.1, abs=TOL)
    assert far.item() == pytest.approx(math.exp(-2.0) * 0.1, abs=TOL)


def test_velocity_and_acceleration_hand_example():
    # One joint moving along x: target 0, 1, 2 (constant velocity), pred 0, 1, 3.
    target = _t([[[[0.0, 0, 0]], [[1.0, 0, 0]], [[2.0, 0, 0]]]])
    pred = _t([[[[0.0, 0, 0]], [[1.0, 0, 0]], [[3.0, 0, 0]]]])
    # velocities: target (1, 1), pred (1, 2) -> errors 0, 1 -> mean 0.5
    assert L.velocity_loss(pred, target).item() == pytest.approx(0.5, abs=TOL)
    # accelerations: target 0, pred 1 -> 1
    assert L.acceleration_loss(pred, target).item() == pytest.approx(1.0, abs=TOL)


def test_bone_loss_hand_example():
    bones = torch.tensor([[0, 1], [1, 2]])
    target = _t([[[[0, 0, 0], [1.0, 0, 0], [1.0, 1.0, 0]]]])  # lengths 1, 1
    pred = _t([[[[0, 0, 0], [2.0, 0, 0], [2.0, 1.0, 0]]]])  # lengths 2, 1
    assert L.bone_loss(pred, target, bones).item() == pytest.approx(0.5, abs=TOL)


def test_foot_loss_counts_only_frames_in_contact():
    # Joint 0 is the toe. Frame 0 on the ground (z = 0.01), frame 1 lifted (z = 0.5), frame 2 anywhere.
    x = _t([[[[0.0, 0, 0.01]], [[0.3, 0.4, 0.01]], [[0.3, 0.4, 0.5]]]])
    # displacement 0->1 is (0.3, 0.4, 0) with contact at frame 0: 0.25; 1->2 also in contact
    # (frame 1 at z = 0.01): 0.49^2 = 0.2401; mean over 2 transitions x 1 toe
    got = L.foot_loss(x, [0], contact_height=0.05)
    assert got.item() == pytest.approx((0.25 + 0.2401) / 2, abs=TOL)
    x_air = x.clone()
    x_air[..., 2] += 1.0
    assert L.foot_loss(x_air, [0], contact_height=0.05).item() == 0.0


def _chain() -> Skeleton:
    # pelvis - left_wrist / right_wrist each with one finger; toes are the ankles
    names = ["pelvis", "left_ankle", "right_ankle", "left_wrist", "right_wrist", "left_index1", "right_index1"]
    return Skeleton.from_names("tiny", names, [-1, 0, 0, 0, 0, 3, 4])


def test_stage_losses_total_is_eq8_with_paper_weights():
    torch.manual_seed(0)
    sk = _chain()
    B, N, J = 2, 5, sk.num_joints
    target = torch.randn(B, N, J, 3, dtype=torch.float64) * 0.3
    actor = torch.randn(B, N, J, 3, dtype=torch.float64) * 0.3
    root_w = torch.zeros(B, N, 3, dtype=torch.float64)
    pred = target + 0.05 * torch.randn_like(target)
    w = L.LossWeights()
    for foot_on in (False, True):
        out = L.stage_losses(pred, target, actor, root_w, sk, sk.body_indices, weights=w, foot_on=foot_on)
        lk = 10 * out["L_vel"] + 1 * out["L_acc"] + 1 * out["L_bone"] + (20 * out["L_foot"] if foot_on else 0)
        expect = 10 * out["L_c"] + 10 * out["L_r"] + 1 * lk
        assert out["loss"].item() == pytest.approx(expect.item(), rel=1e-12)


def test_stage_losses_hand_terms_use_absolute_finger_positions():
    # Fingers are stored relative to the wrist; L_r must use absolute positions (wrist + offset).
    sk = _chain()
    target = torch.zeros(1, 1, sk.num_joints, 3, dtype=torch.float64)
    actor = torch.zeros_like(target)
    target[..., 3, :] = _t([1.0, 0, 0])  # left wrist at x = 1
    target[..., 5, :] = _t([0.5, 0, 0])  # left finger 0.5 beyond it -> absolute x = 1.5
    pred = target.clone()
    pred[..., 5, :] = _t([0.0, 0, 0])  # synthesized finger on the wrist -> absolute distance 1
    out = L.stage_losses(
        pred, target, actor, torch.zeros(1, 1, 3, dtype=torch.float64), sk, sk.hand_indices,
        weights=L.LossWeights(), foot_on=False,
    )
    # two finger joints, one off: exp(-1.5) * |1.5 - 1| / 2
    assert out["L_r"].item() == pytest.approx(math.exp(-1.5) * 0.5 / 2, abs=TOL)
    assert out["L_c"].item() == pytest.approx(0.25 / 2, abs=TOL)
    # bone wrist->finger: 0.5 vs 0 (the right hand's bone is exact) -> 0.25 / 2
    assert out["L_bone"].item() == pytest.approx(0.25 / 2, abs=TOL)


def test_stage_losses_are_zero_at_the_ground_truth_and_grad_flows():
    sk = SMPLH52
    torch.manual_seed(1)
    target = torch.randn(1, 4, sk.num_joints, 3, dtype=torch.float64) * 0.2
    actor = torch.randn_like(target)
    root_w = torch.zeros(1, 4, 3, dtype=torch.float64)
    idx = np.arange(sk.num_joints)
    out = L.stage_losses(target.clone(), target, actor, root_w, sk, idx, weights=L.LossWeights(), foot_on=False)
    for k in ("L_c", "L_r", "L_vel", "L_acc", "L_bone"):
        assert out[k].item() == pytest.approx(0.0, abs=1e-12), k
    pred = (target + 0.01).requires_grad_(True)
    out = L.stage_losses(pred, target, actor, root_w, sk, sk.body_indices, weights=L.LossWeights(), foot_on=True)
    out["loss"].backward()
    g = pred.grad
    assert torch.isfinite(g).all()
    assert g[..., sk.body_indices, :].abs().sum() > 0
    assert g[..., sk.hand_indices, :].abs().sum() == 0  # the body stage does not train the fingers
