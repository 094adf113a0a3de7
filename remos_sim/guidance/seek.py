"""Contact seeking: bring together the parts an interaction calls to touch.

A :class:`TouchPlan` says, frame by frame, which pairs of parts should touch (a reactor part against
an actor part, one of them a hand; parts of :data:`remos_sim.capsules.CONTACT_PARTS`). It comes from
the touch predictor (:mod:`remos_sim.nn.touch`, from the actor's motion alone) or, for tests and
oracle rows of a benchmark, from a clip's planned contacts. The contact guidance turns it into:

  - a pull ``1/2 w max(0, d - tol)^2`` on the surface distance d between the pair's capsules: the
    nearest pair of capsules on the body stage (the hand reaches, or the whole body steps toward an
    actor hand that reaches for its chest; a hand pair too far apart for the arm is met by the whole
    body stepping in, walking up to the partner), every palm and finger capsule of a touching reactor
    hand on the hand stage (the fingers close on the partner's hand: a grasp; a palm lies flat on a chest);
  - an overlap allowance: the pair's own capsules may overlap by ``overlap`` before the penetration
    term pushes them apart (a firm grip or push overlaps the capsules a little);
  - the expected-hand mask of the push term: a reactor hand that touches the actor where the plan calls
    for no touch is pushed off.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import numpy as np
import torch
from torch import Tensor

from remos_sim.capsules import CONTACT_PARTS, CapsuleSet, contact_part_indices
from remos_sim.errors import InputError

HAND_SIDES = ("left_hand", "right_hand")


@dataclasses.dataclass(frozen=True)
class TouchPlan:
    """Attributes:
      pairs: (P,) pair names ``"reactor:<part>|actor:<part>"``.
      weight: (N, P) float32 in [0, 1]: how strongly each pair is called for at each frame of the clip.
    """

    pairs: tuple[str, ...]
    weight: np.ndarray

    def __post_init__(self) -> None:
        w = np.asarray(self.weight, dtype=np.float32)
        if w.ndim != 2 or w.shape[1] != len(self.pairs) or not np.isfinite(w).all():
            raise InputError(f"touch plan: weight must be finite (N, {len(self.pairs)}), got {w.shape}")
        for p in self.pairs:
            parse_pair(p)
        object.__setattr__(self, "weight", np.clip(w, 0.0, 1.0))

    @property
    def num_frames(self) -> int:
        return self.weight.shape[0]

    @classmethod
    def from_probabilities(cls, pairs: Sequence[str], prob: np.ndarray, threshold: float = 0.5) -> TouchPlan:
        """The pairs whose (N, P) probability exceeds `threshold`, each with weight 1 (only those kept)."""
        on = np.asarray(prob) > threshold
        keep = np.flatnonzero(on.any(0))
        return cls(tuple(pairs[k] for k in keep), on[:, keep].astype(np.float32))

    @classmethod
    def from_contacts(cls, contacts: Sequence[dict], num_frames: int) -> TouchPlan:
        """The planned contacts of a synthetic clip's meta_json (``{"hand", "other", "start", "end"}``)."""
        pairs: list[str] = []
        rows: list[np.ndarray] = []
        for c in contacts:
            a, b = c["hand"], c["other"]
            pair = f"{b}|{a}" if a.startswith("actor:") else f"{a}|{b}"
            if pair not in pairs:
                pairs.append(pair)
                rows.append(np.zeros(num_frames, np.float32))
            rows[pairs.index(pair)][max(0, int(c["start"])) : min(num_frames, int(c["end"]))] = 1.0
        w = np.stack(rows, 1) if rows else np.zeros((num_frames, 0), np.float32)
        return cls(tuple(pairs), w)

    def window(self, start: int, length: int) -> np.ndarray:
        """(W, P) weights of frames ``[start, start + length)`` (zero past the plan's end)."""
        out = np.zeros((length, len(self.pairs)), np.float32)
        seg = self.weight[start : start + length]
        out[: len(seg)] = seg
        return out


def parse_pair(pair: str) -> tuple[str, str]:
    """(reactor part, actor part) of ``"reactor:<part>|actor:<part>"``."""
    r, _, a = pair.partition("|")
    rw, _, rp = r.partition(":")
    aw, _, ap = a.partition(":")
    if rw != "reactor" or aw != "actor" or rp not in CONTACT_PARTS or ap not in CONTACT_PARTS:
        raise InputError(f"touch plan: {pair!r} is not 'reactor:<part>|actor:<part>' with parts "
                         f"{', '.join(CONTACT_PARTS)}")
    return rp, ap


@dataclasses.dataclass(frozen=True)
class SeekGroups:
    """The capsule groups of a plan's pairs in one capsule table (indices into it).

    Attributes:
      reactor, actor: per pair, (C_r,) and (C_a,) int64 tensors of the capsules of its two parts.
      reactor_hand: per pair, the reactor's hand side (0 left, 1 right) or -1 where its part is no hand.
      reach: per pair, (C_r,) capsules that each seek on their own on the hand stage (palm and fingers of
        a touching reactor hand); empty: the group's nearest capsule seeks.
    """

    reactor: tuple[Tensor, ...]
    actor: tuple[Tensor, ...]
    reactor_hand: tuple[int, ...]
    reach: tuple[Tensor, ...]

    @classmethod
    def build(cls, pairs: Sequence[str], capsules: CapsuleSet, device) -> SeekGroups:
        t = lambda v: torch.as_tensor(np.asarray(v, dtype=np.int64), device=device)  # noqa: E731
        rs, as_, hand, reach = [], [], [], []
        for p in pairs:
            rp, ap = parse_pair(p)
            ri, ai = contact_part_indices(capsules, rp), contact_part_indices(capsules, ap)
            if len(ri) == 0 or len(ai) == 0:
                raise InputError(f"touch plan: pair {p!r} has no capsules on skeleton {capsules.names[:3]}...")
            rs.append(t(ri))
            as_.append(t(ai))
            hand.append(HAND_SIDES.index(rp) if rp in HAND_SIDES else -1)
            own = [i for i in ri if capsules.part[i] in ("hand", "finger")] if rp in HAND_SIDES else []
            reach.append(t(own))
        return cls(tuple(rs), tuple(as_), tuple(hand), tuple(reach))


def seek_energy(sd: Tensor, weight: Tensor, groups: SeekGroups, *, tol: float, per_capsule: bool,
                reach: float = float("inf"), approach: float = 0.0, room: Tensor | None = None,
                sd_body: Tensor | None = None, wrt: Tensor | None = None) -> Tensor:
    """``sum_k sum_n 1/2 w_nk max(0, d_nk - tol)^2 / |grad d_nk|^2`` [m^2] over the batch.

    Dividing by the squared gradient norm of each frame's distance (taken with respect to `wrt`, the
    reactor's (B, W, J, 3) joints, held fixed) makes a step of size w a Gauss-Newton step: it closes
    the share w of the gap whatever the capsules' geometry (a point past a capsule's child joint moves
    up to 1.8 times as far as its joints; a plain gradient step overshoots there), and for a pair met by
    stepping in (`sd_body`) whatever the number of joints that move together. Without `wrt` (or
    on the hand stage's per-capsule seeks) the plain ``1/2 w max(0, d - tol)^2``.

    Args:
      sd: (B, W, Ca, Cb) signed surface distances actor x reactor capsules [m].
      sd_body: the same distances, differentiable in the reactor's rigid horizontal translation of each
        frame only; used for pairs whose reactor part is no hand (an actor hand reaching for the chest
        is met by the reactor stepping in, not by its chest bending out), and for the approach below.
        None: `sd`, and no approach.
      weight: (B or 1, W, P) how strongly pair k is called for at frame n (the plan times any boost).
      reach: [m] a pair farther apart than this in the estimate is not pulled: a touch the plan calls
        for where the sample is nowhere near it (a wrong call of the predictor, or another timing) does
        not drag the body across the scene.
      approach: [m] a hand pair farther apart than `reach` but closer than this is met by the reactor
        stepping in (`sd_body`) until it is within half the reach, where the hand's own pull takes
        over: a reactor that stops short of its partner walks up rather than overstretching its arm.
        0 (or <= reach): off.
      room: (B, W) [m] how much closer the reactor's body may come to the actor's at each frame; the
        approach steps in by no more (a hand on the far side is not reached through the partner's
        body). None: no limit.
      per_capsule: True (hand stage): each palm/finger capsule of a touching reactor hand seeks on its
        own; False: the pair's nearest two capsules.
    """
    total = sd.new_zeros(())
    for k, (ri, ai) in enumerate(zip(groups.reactor, groups.actor, strict=True)):
        w = weight[..., k]
        if not bool((w > 0).any()):
            continue
        hand = groups.reactor_hand[k] >= 0
        rigid = sd_body is not None and not hand
        d = (sd_body if rigid else sd)[..., ai, :][..., ri]  # (B, W, C_a, C_r)
        own = groups.reach[k]
        if per_capsule and len(own):
            d = sd[..., ai, :][..., own].amin(-2)  # (B, W, C_own): each capsule to the actor part
            v = 0.5 * (torch.relu(d - tol) ** 2 * (d.detach() < reach)).sum(-1)
        else:
            dmin = d.amin((-1, -2))  # (B, W)
            v = _gauss_newton(0.5 * torch.relu(dmin - tol) ** 2 * (dmin.detach() < reach), dmin, wrt, rigid)
            if hand and sd_body is not None and approach > reach:
                far = (dmin.detach() >= reach) & (dmin.detach() < approach)
                if bool(far.any()):
                    step = sd_body[..., ai, :][..., ri].amin((-1, -2))  # the same values, stepping in
                    goal = torch.full_like(step, 0.5 * reach).detach()
                    if room is not None:
                        goal = torch.maximum(goal, step.detach() - room)
                    v = v + _gauss_newton(0.5 * torch.relu(step - goal) ** 2 * far, step, wrt, True)
        total = total + (w * v).sum()
    return total


def _gauss_newton(v: Tensor, dmin: Tensor, wrt: Tensor | None, rigid: bool) -> Tensor:
    """(B, W) energies `v` of the frames' distances `dmin` divided by each frame's squared gradient norm
    (with respect to `wrt`; unchanged without it): see :func:`seek_energy`."""
    if wrt is None or not dmin.requires_grad:
        return v
    (gd,) = torch.autograd.grad(dmin.sum(), wrt, retain_graph=True, allow_unused=True)
    if gd is None:
        return v
    g2 = (gd.detach() ** 2).sum(-1)  # (B, W, J): each frame's distance depends on that frame's joints alone
    # Stepping in (`sd_body`), every joint carries its frame's whole translation gradient G and the step
    # moves the body by it, so the scale is |G|^2 (one joint's), not J |G|^2.
    return v / (g2.mean(-1) if rigid else g2.sum(-1)).clamp(min=0.25)


def overlap_allowance(weight: Tensor, groups: SeekGroups, shape: Sequence[int], overlap: float) -> Tensor:
    """(B or 1, W, Ca, Cb) overlap [m] each actor x reactor capsule pair may have before it counts as
    penetration: `overlap` on the capsules of pairs called for at that frame, 0 elsewhere."""
    out = torch.zeros(*weight.shape[:2], *shape, dtype=weight.dtype, device=weight.device)
    for k, (ri, ai) in enumerate(zip(groups.reactor, groups.actor, strict=True)):
        on = (weight[..., k] > 0).to(out.dtype)[..., None, None] * overlap
        sub = out[..., ai, :]
        sub[..., ri] = torch.maximum(sub[..., ri], on.expand(*on.shape[:2], len(ai), len(ri)))
        out[..., ai, :] = sub
    return out


def expected_hands(weight: Tensor, groups: SeekGroups) -> Tensor:
    """(B or 1, W, 2) bool: the plan calls for the reactor's (left, right) hand to touch the actor."""
    out = torch.zeros(*weight.shape[:2], 2, dtype=torch.bool, device=weight.device)
    for k, side in enumerate(groups.reactor_hand):
        if side >= 0:
            out[..., side] |= weight[..., k] > 0
    return out
