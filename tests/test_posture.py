"""Postures and hands the generator's bodies lack: the posture jitter of the touch predictor's training, the
relaxed hands given to a body-only actor, and the shipped predictor's robustness to both."""

from __future__ import annotations

import numpy as np
import pytest

from remos_sim.motion.augment import PostureJitter, jitter_posture, upper_body_joints
from remos_sim.motion.normalize import hip_joints, hip_line_yaw
from remos_sim.skeleton import SMPLH52, body_skeleton
from remos_sim.synth import SynthConfig, generate_clip
from remos_sim.synth.fingers import relaxed_fingers


@pytest.fixture(scope="module")
def handshake():
    return generate_clip("handshake", 4242, SynthConfig(seconds=4))


def _facing(x: np.ndarray, skeleton) -> np.ndarray:
    left, right = hip_joints(skeleton)
    yaw = hip_line_yaw(x[:, left] - x[:, right])
    return np.stack([np.cos(yaw), np.sin(yaw), np.zeros_like(yaw)], -1)  # (N, 3)


def _turn(x: np.ndarray, yaw: float, shift) -> np.ndarray:
    c, s = np.cos(yaw), np.sin(yaw)
    return x @ np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]).T + np.asarray(shift)


def test_jitter_posture_leans_the_upper_body_rigidly_about_the_root(handshake):
    """Zero: the input. A pitch moves the head forward along the facing by about its height over the root
    times sin(pitch); a roll moves it toward the right; bones inside the upper body and from the root to it
    keep their lengths (1e-9 m); legs and feet do not move (float64)."""
    sk, x = handshake.skeleton, handshake.actor.astype(np.float64)
    np.testing.assert_array_equal(jitter_posture(x, sk), x)
    lean = jitter_posture(x, sk, pitch_deg=10.0)
    head, fwd = sk.index("head"), _facing(x, sk)
    moved = lean[:, head] - x[:, head]
    rise = x[:, head, 2] - x[:, 0, 2]
    np.testing.assert_allclose(np.sum(moved * fwd, -1), rise * np.sin(np.radians(10.0)), rtol=0.05)
    np.testing.assert_allclose(sk.bone_lengths(lean), sk.bone_lengths(x), atol=1e-9)
    upper = upper_body_joints(sk)
    assert sk.index("left_wrist") in upper and sk.index("left_hip") not in upper and 0 not in upper
    legs = np.setdiff1d(np.arange(sk.num_joints), np.r_[upper, 0])
    np.testing.assert_array_equal(lean[:, legs], x[:, legs])
    roll = jitter_posture(x, sk, roll_deg=8.0)
    left = np.cross([0.0, 0.0, 1.0], fwd)  # the person's left
    assert np.all(np.sum((roll[:, head] - x[:, head]) * left, -1) < -0.02)
    shifted = jitter_posture(x, sk, root_forward_m=0.05, root_up_m=-0.02)
    np.testing.assert_allclose(shifted[:, 0] - x[:, 0], 0.05 * fwd + [0.0, 0.0, -0.02], atol=1e-12)
    np.testing.assert_array_equal(shifted[:, 1:], x[:, 1:])


def test_jitter_posture_turns_with_the_person(handshake):
    """A rigid move of the input (a turn about Z, a floor shift) moves the jittered output by the same move."""
    sk, x = handshake.skeleton, handshake.actor.astype(np.float64)
    draw = PostureJitter().draw(np.random.default_rng(3))
    a = _turn(jitter_posture(x, sk, **draw), 0.9, [1.0, -2.0, 0.0])
    b = jitter_posture(_turn(x, 0.9, [1.0, -2.0, 0.0]), sk, **draw)
    np.testing.assert_allclose(a, b, atol=1e-9)


def test_relaxed_fingers_come_close_to_the_generators_resting_hands():
    """On a shadow walk (hands at rest: the generator's default hand), the relaxed hands from the arms alone
    lie within 25 mm of the generated finger joints on average (the hand's size and the palm's heading
    differ a little), where the previous fit (the model's mean finger pose turned with the clip's mean
    facing) was about 100 mm off."""
    clip = generate_clip("shadow_walk", 7, SynthConfig(seconds=4))
    x = clip.actor.astype(np.float64)
    hands = SMPLH52.hand_indices
    err = np.linalg.norm(relaxed_fingers(x)[:, hands] - x[:, hands], axis=-1).mean()
    assert err < 0.025, err
    np.testing.assert_array_equal(relaxed_fingers(x)[:, SMPLH52.body_indices], x[:, SMPLH52.body_indices])


def test_relaxed_fingers_follow_the_forearm_and_the_person(handshake):
    """Each hand points along its forearm (elbow to wrist: the middle knuckle within 25 degrees of it), and a
    rigid move of the body moves the hands by the same move (1e-9 m)."""
    x = handshake.actor.astype(np.float64)
    out = relaxed_fingers(x)
    for side in ("left", "right"):
        ix = {n: SMPLH52.index(f"{side}_{n}") for n in ("elbow", "wrist", "middle1")}
        fore = out[:, ix["wrist"]] - out[:, ix["elbow"]]
        hand = out[:, ix["middle1"]] - out[:, ix["wrist"]]
        cos = np.sum(fore * hand, -1) / np.linalg.norm(fore, axis=-1) / np.linalg.norm(hand, axis=-1)
        assert np.all(cos > np.cos(np.radians(25.0))), cos.min()
    np.testing.assert_allclose(relaxed_fingers(_turn(x, -2.0, [0.5, 3.0, 0.0])), _turn(out, -2.0, [0.5, 3.0, 0.0]),
                               atol=1e-9)


def test_a_body_only_actor_gets_relaxed_hands_on_the_shipped_model(handshake):
    """fit_to_model brings a body-only smplh22 actor onto the shipped smplh52 checkpoint with the relaxed hands
    of its arms; the body joints are its own, and the clip stays body-only."""
    from remos_sim.nn.checkpoint import SHIPPED_CHECKPOINT, load_model
    from remos_sim.sampling import fit_to_model

    model, _ = load_model(SHIPPED_CHECKPOINT)
    body = body_skeleton(handshake.skeleton)
    x = handshake.actor[:, : body.num_joints]
    clip = handshake.replace(actor=x, reactor=handshake.reactor[:, : body.num_joints], skeleton=body,
                             body_only=True)
    fit = fit_to_model(clip, model)
    assert fit.skeleton.name == model.skeleton.name and fit.body_only
    np.testing.assert_array_equal(fit.actor[:, : body.num_joints], x)
    full = np.zeros((len(x), SMPLH52.num_joints, 3))
    full[:, : body.num_joints] = x
    np.testing.assert_allclose(fit.actor, relaxed_fingers(full), atol=1e-6)


def test_the_shipped_touch_predictor_calls_a_handshake_whatever_the_posture(handshake):
    """The shipped predictor, trained with posture jitter, still calls the right hands of a handshake whose
    actor leans forward 12 degrees and sideways 5, its root 5 cm behind the hip centre (the predictor trained
    without the jitter called none of them): at least 90 % of the planned frames, +-0.15 s."""
    from remos_sim.nn.touch import default_touch_dir, load_touch, touch_targets

    pred = load_touch(default_touch_dir())
    sk = handshake.skeleton
    leaned = jitter_posture(handshake.actor, sk, pitch_deg=12.0, roll_deg=5.0, root_forward_m=-0.05)
    pairs = list(pred.cfg.pairs)
    want = touch_targets(handshake.meta["contacts"], handshake.num_frames, pairs) > 0.5
    assert want.any()
    got = pred.predict(leaned, sk, handshake.fps) > pred.cfg.threshold
    tol = 3
    near = np.zeros_like(got)
    for s in range(-tol, tol + 1):
        near |= np.roll(got, s, axis=0)
    assert (want & near).sum() >= 0.9 * want.sum(), ((want & near).sum(), want.sum())
