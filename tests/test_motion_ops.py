"""Normalization (Sec. 5.1) and its inverse, hand-interaction masks, mirroring, swap, windows, splits."""

import numpy as np
import pytest
import torch

from remos_sim import InputError, PairClip
from remos_sim.motion import augment, dataset, masks
from remos_sim.motion.normalize import denormalize, facing_yaw, normalize, rotate_z
from remos_sim.skeleton import SMPLH22, SMPLH52


def _pair(N=8, skeleton=SMPLH52, seed=0):
    rng = np.random.default_rng(seed)
    a = rng.normal(scale=0.5, size=(N, skeleton.num_joints, 3)) + [0.0, 0.0, 1.0]
    r = rng.normal(scale=0.5, size=(N, skeleton.num_joints, 3)) + [1.0, 0.5, 1.0]
    return a, r


@pytest.mark.parametrize("skeleton", [SMPLH52, SMPLH22])
def test_normalize_and_inverse_agree_to_1e6(skeleton):
    a, r = _pair(skeleton=skeleton)
    n = normalize(a.astype(np.float32), r.astype(np.float32), skeleton)
    assert np.abs(n.actor[:, 0]).max() == 0.0  # the actor's root is the origin at every frame
    np.testing.assert_allclose(denormalize(n.actor, n.root_w, skeleton), a, atol=1e-6)
    np.testing.assert_allclose(denormalize(n.reactor, n.root_w, skeleton), r, atol=1e-6)


@pytest.mark.parametrize("skeleton", [SMPLH52, SMPLH22])
def test_facing_normalization_inverts_to_1e6_and_ignores_the_world_heading(skeleton):
    a, r = _pair(skeleton=skeleton)
    n = normalize(a, r, skeleton, face=True)
    np.testing.assert_allclose(denormalize(n.actor, n.root_w, skeleton, n.yaw), a, atol=1e-6)
    np.testing.assert_allclose(denormalize(n.reactor, n.root_w, skeleton, n.yaw), r, atol=1e-6)
    # the same pair turned by any heading and moved on the floor normalizes to the same arrays
    for turn in (0.7, -2.5, np.pi):
        a2, r2 = (rotate_z(x, np.float64(turn)) + [3.0, -1.0, 0.0] for x in (a, r))
        t = normalize(a2, r2, skeleton, face=True)
        np.testing.assert_allclose(t.actor, n.actor, atol=1e-9)
        np.testing.assert_allclose(t.reactor, n.reactor, atol=1e-9)
        assert np.isclose(np.angle(np.exp(1j * (t.yaw - n.yaw - turn))), 0.0, atol=1e-9)


@pytest.mark.parametrize("backend", [np.asarray, torch.as_tensor])
def test_window_frame_keeps_the_actors_trajectory_and_inverts_to_1e6(backend):
    a, r = _pair()
    a[:, :, 0] += np.linspace(0.0, 0.7, len(a))[:, None]  # the actor walks 0.7 m along X
    n = normalize(backend(a), backend(r), SMPLH52, face=True, window_frame=True)
    root = np.asarray(n.root_w)
    np.testing.assert_allclose(root, np.broadcast_to(root[:1], root.shape), atol=0)  # one origin per window
    assert root[0, 2] == 0.0  # on the floor: heights are kept
    actor_root = np.asarray(n.actor)[:, 0]
    np.testing.assert_allclose(actor_root[0, :2], 0.0, atol=1e-12)  # the actor starts at the origin...
    np.testing.assert_allclose(actor_root[:, 2], a[:, 0, 2], atol=1e-12)  # ...at its own height
    step = np.linalg.norm(np.diff(actor_root[:, :2], axis=0), axis=-1)  # ...and moves as it did
    np.testing.assert_allclose(step, np.linalg.norm(np.diff(a[:, 0, :2], axis=0), axis=-1), atol=1e-9)
    for x, ref in ((n.actor, a), (n.reactor, r)):
        np.testing.assert_allclose(np.asarray(denormalize(x, n.root_w, SMPLH52, n.yaw)), ref, atol=1e-6)
    a2, r2 = (rotate_z(x, np.float64(1.1)) + [3.0, -1.0, 0.0] for x in (a, r))  # any heading and place
    t = normalize(a2, r2, SMPLH52, face=True, window_frame=True)
    np.testing.assert_allclose(t.reactor, np.asarray(n.reactor), atol=1e-9)


def test_facing_yaw_reads_the_hip_line():
    a = np.zeros((3, SMPLH22.num_joints, 3))
    a[:, SMPLH22.index("left_hip")] = [0.0, 0.1, 0.9]  # left hip at +Y: the person faces +X
    a[:, SMPLH22.index("right_hip")] = [0.0, -0.1, 0.9]
    assert facing_yaw(a, SMPLH22) == pytest.approx(0.0, abs=1e-12)
    b = rotate_z(a, np.float64(np.pi / 2))  # now facing +Y
    assert facing_yaw(b, SMPLH22) == pytest.approx(np.pi / 2, abs=1e-12)
    assert float(facing_yaw(torch.tensor(b), SMPLH22)) == pytest.approx(np.pi / 2, abs=1e-6)
    n = normalize(b, None, SMPLH22, face=True)  # after the turn the hip line is along Y again
    hips = n.actor[0, [SMPLH22.index("left_hip"), SMPLH22.index("right_hip")]]
    np.testing.assert_allclose(hips[:, 0], 0.0, atol=1e-12)
    assert hips[0, 1] > hips[1, 1]


def test_normalize_fingers_relative_to_their_wrist():
    a, r = _pair()
    n = normalize(a, r, SMPLH52)
    s = SMPLH52
    j, w = s.index("right_ring2"), s.index("right_wrist")
    np.testing.assert_allclose(n.reactor[:, j], r[:, j] - r[:, w], atol=1e-12)
    np.testing.assert_allclose(n.reactor[:, w], r[:, w] - a[:, 0], atol=1e-12)


def test_normalize_works_in_torch_with_gradients():
    a, r = _pair()
    rt = torch.tensor(r, requires_grad=True)
    n = normalize(torch.tensor(a), rt, SMPLH52)
    back = denormalize(n.reactor, n.root_w, SMPLH52)
    back.sum().backward()
    np.testing.assert_allclose(back.detach().numpy(), r, atol=1e-12)
    assert torch.allclose(rt.grad, torch.ones_like(rt))


def test_hand_interaction_mask_thresholds_wrist_to_nearest_body_joint():
    s = SMPLH22
    a = np.zeros((3, 22, 3))
    r = np.full((3, 22, 3), 10.0)
    # frame 1: the actor's right wrist 0.1 m from one of the reactor's body joints
    a[1, s.wrists[1]] = r[1, s.index("spine3")] + [0.1, 0.0, 0.0]
    m = masks.hand_interaction(a, r, s, threshold=0.25)
    assert m.shape == (3, 2)
    assert m.tolist() == [[False, False], [False, True], [False, False]]
    np.testing.assert_allclose(masks.wrist_distances(a, r, s)[1, 1], 0.1)
    fm = masks.finger_mask(np.asarray([[True, False]]), SMPLH52)
    assert fm.shape == (1, 30) and fm[0, :15].all() and not fm[0, 15:].any()


def test_mirroring_twice_is_the_identity_and_swaps_sides():
    a, r = _pair()
    m = augment.mirror_joints(a, SMPLH52)
    np.testing.assert_array_equal(augment.mirror_joints(m, SMPLH52), a)
    lw, rw = SMPLH52.wrists
    np.testing.assert_array_equal(m[:, lw], a[:, rw] * [-1, 1, 1])
    # a mirrored clip keeps its bone lengths
    np.testing.assert_allclose(SMPLH52.bone_lengths(m)[:, :21].sum(), SMPLH52.bone_lengths(a)[:, :21].sum())
    clip = PairClip(actor=a, reactor=r, skeleton=SMPLH52, fps=20, body_only=False)
    twice = augment.mirror_clip(augment.mirror_clip(clip))
    np.testing.assert_allclose(twice.reactor, clip.reactor)
    assert twice.meta["mirrored"] is False


def test_swap_roles():
    a, r = _pair()
    clip = PairClip(actor=a, reactor=r, skeleton=SMPLH52, fps=20, body_only=False)
    s = augment.swap_roles(clip)
    np.testing.assert_array_equal(s.actor, clip.reactor)
    np.testing.assert_array_equal(s.reactor, clip.actor)
    with pytest.raises(InputError, match="actor-only"):
        augment.swap_roles(clip.replace(reactor=None))


def test_windows_cover_the_clip():
    assert dataset.window_starts(50, 20, 10).tolist() == [0, 10, 20, 30]
    assert dataset.window_starts(45, 20, 10).tolist() == [0, 10, 20, 25]
    assert dataset.window_starts(19, 20, 10).tolist() == []
    a, r = _pair(N=30)
    clips = [PairClip(actor=a, reactor=r, skeleton=SMPLH52, fps=20, body_only=False)] * 2
    w = dataset.make_windows(clips, window=20, stride=5)
    assert w["actor"].shape == (6, 20, 52, 3)
    np.testing.assert_array_equal(w["reactor"][4], r[5:25].astype(np.float32))
    assert w["clip"].tolist() == [0, 0, 0, 1, 1, 1]


def test_spread_samples_every_part_of_a_sorted_split():
    items = [f"{fam}_{i}" for fam in "abcdefg" for i in range(50)]  # 7 families of 50, sorted by name
    picked = dataset.spread(items, 14)
    order = [items.index(p) for p in picked]
    assert len(picked) == 14 and order == sorted(set(order)) and picked[0] == items[0] and picked[-1] == items[-1]
    assert {p[0] for p in picked} == set("abcdefg")  # the first 14 would all be family "a"
    assert dataset.spread(items, None) == items and dataset.spread(items, 999) == items


def test_splits_are_by_whole_clip_and_disjoint():
    names = [f"c{i}" for i in range(20)]
    parts = dataset.split_by_clip(names, [0.8, 0.1, 0.1], seed=3)
    assert [len(p) for p in parts] == [16, 2, 2]
    assert sorted(sum(parts, [])) == sorted(names)
    assert parts == dataset.split_by_clip(names, [0.8, 0.1, 0.1], seed=3)
    with pytest.raises(InputError):
        dataset.split_by_clip(names, [0.5, 0.1])


def test_split_folders(tmp_path):
    from remos_sim import save_pair

    a, r = _pair()
    clip = PairClip(actor=a, reactor=r, skeleton=SMPLH52, fps=20, body_only=False)
    save_pair(clip, tmp_path / "train" / "x.npz")
    assert len(dataset.load_split(tmp_path, "train")) == 1
    with pytest.raises(InputError, match="no split 'test'; it has \\['train'\\]"):
        dataset.list_split(tmp_path, "test")
