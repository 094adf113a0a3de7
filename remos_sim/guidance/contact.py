"""Contact-feedback guidance: the reactor is sampled with the simulator in the loop (Eq. 11).

At the denoising steps of a schedule, the current body estimate X_B^(0) of the reactor (with the
actor) is tracked on the MuJoCo humanoids (:func:`remos_sim.physics.tracker.track_arrays`), and the
simulation's contact statistics shape a differentiable objective G of X_B^(0). Fused sampling tracks
the whole clip at once (the windows' averaged estimate: the same run the physical metrics make of the
result, with the state carried across windows); chained sampling tracks each window as it comes.

  - inter-person penetration: ``1/2 sum w_ij max(0, r_i + r_j - d_ij)^2`` over actor x reactor
    capsule pairs, ``w_ij = 1 + min(max_pair_boost, force_ij / force_scale + depth_ij / depth_scale)``
    where the simulation found the pair in contact (else 1);
  - contact seeking, where a touch plan is given (:mod:`remos_sim.guidance.seek`: which reactor part
    touches which actor part at each frame, from the touch predictor): the pair is pulled together
    with Gauss-Newton steps, its own overlap is allowed, and a pair the simulation found apart is pulled
    twice as hard; a hand pair beyond the arm's reach (``seek_reach`` to ``seek_approach``) is met by
    the reactor stepping in (walking up) instead; from ``seek_start_t`` (300 of 500), earlier than the
    other terms, so the network has steps left to make the reach its own;
  - hand contact consistency: without a plan, a reactor hand that the interaction mask (Eq. 4) of the
    estimate says interacts but the simulation shows not touching is pulled onto the actor,
    ``1/2 max(0, d_hand)^2``; a hand that touches where the plan (or mask) expects none is pushed off
    to `push_margin`;
  - ground: ``1/2 sum_c max(0, -bottom_c)^2`` and floating ``1/2 max(0, lowest - 5 mm)^2`` per frame,
    over the geometry MuJoCo collides with the floor (the 8 corners of each box sole, posed from the
    ankle and toe with the actor's sole model held fixed, and the ground-colliding capsules; not the
    foot and shin capsules, see :mod:`remos_sim.physics.ground`), and foot skating by foot locking
    ``1/2 |x_foot - mean_run x_foot|^2`` of each foot (horizontal; mean of ankle and toe) while it is on
    the ground, toward its mean place over that run of contact frames: on the ground is its sole below
    1 cm (the plausibility metrics' definition) or, after a simulation, standing on the floor there
    (the foot the humanoid plants, which the ground terms bring down);
  - projection (PhysDiff-style): where tracking needed a residual root force above
    `residual_threshold`, ``1/2 c_n |X_n - X_sim,n|^2`` pulls the estimate toward the simulated pose;
  - bones: ``1/2 sum (|bone_n| - mean_n |bone_n|)^2`` (the mean held fixed) keeps the joints the
    terms above move on one rigid skeleton across the window.

Every term is a half squared violation in metres, so its gradient is the violation itself and an
Eq. 11 step with ``gamma * weight = 0.3`` removes about 30 % of an isolated violation (of every slide
of a contact run alike, for skating; keep each ``gamma * weight`` at most 1). Each step is taken in
a temporal metric (``smooth``): a violation that lasts over many frames is removed at that rate, one
at a single frame is spread over its neighbours, so the step adds no frame-to-frame jitter.
Between simulation steps the kinematic terms are evaluated every step with the last statistics.
Without a simulation (``simulate=False``) the statistics come from the capsules themselves (no
forces, no residual).

The term plugs into :func:`remos_sim.sampling.synthesize` like the spatial guidance
(:class:`remos_sim.guidance.GuidanceTerm`): ``objective(reactor_body, ctx, t)`` on the (B, W, J_B, 3)
normalized body estimate; world joints are normalized + ``ctx.root_w``.
"""

from __future__ import annotations

import dataclasses
import threading
from collections.abc import Callable, Mapping
from concurrent.futures import ThreadPoolExecutor
from typing import Literal

import numpy as np
import torch
from torch import Tensor

from remos_sim.capsules import body_capsules
from remos_sim.errors import InputError
from remos_sim.guidance import ClipEstimate, capsule_terms, seek
from remos_sim.guidance.capsule_terms import TorchCapsules, TorchSoles
from remos_sim.guidance.seek import SeekGroups, TouchPlan
from remos_sim.motion.masks import DEFAULT_THRESHOLD, hand_interaction
from remos_sim.motion.normalize import fingers_from_wrist, rotate_z
from remos_sim.skeleton import Skeleton, body_skeleton

WEIGHT_NAMES = ("penetration", "hand_pull", "hand_push", "ground", "floating", "skating", "projection",
                "bones", "finger_penetration", "seek", "finger_seek")


@dataclasses.dataclass(frozen=True, kw_only=True)
class ContactGuidanceConfig:
    """Attributes:
      gamma: the Eq. 11 scale of the whole term; the weights below are relative to it.
      start_t: the kinematic terms act at denoising steps t <= start_t (t in [0, T), T = 500 by default).
      sim_at: the simulation runs at the first step with t <= each of these (a few late steps);
        empty: never (kinematic statistics only).
      simulate: False: contact statistics from the capsules, no MuJoCo (cheap; no forces, no residual).
      w_penetration, w_hand_pull, w_hand_push, w_ground, w_floating, w_skating, w_projection: term weights.
      w_bones: weight of the bone-length term, which keeps the guided joints on a rigid skeleton.
      w_seek: weight of contact seeking (:mod:`remos_sim.guidance.seek`): the parts a touch plan calls
        for are pulled together (replaces the mask-based hand pull where a plan is given).
      w_finger_seek: the seek weight of the hand stage, where every palm and finger capsule of a touching
        hand seeks on its own (the phalanges share joints, so their pulls add up).
      seek_start_t: contact seeking acts on the body at steps t <= seek_start_t (earlier than the other
        terms: the network then has steps left to make the reach its own); on the hand stage, like every
        term, from start_t.
      seek_tol: [m] surface distance within which a called-for pair touches (no pull).
      seek_reach: [m] a called-for pair farther apart than this in the estimate is not pulled (a wrong
        call does not drag the body across; the shipped model's handshakes miss by 0.1-0.3 m).
      seek_approach: [m] on the body stage, a called-for hand pair farther apart than `seek_reach` but
        closer than this is met by the reactor stepping in (each frame's rigid horizontal translation,
        as a push is met) until the hands are within half the reach; 0: off (see seek.seek_energy).
      approach_clearance: [m] the approach steps in no closer than this between the persons' trunks
        (torso, head and leg capsules): a hand beyond the partner's body is not reached through it.
      touch_overlap: [m] overlap the capsules of a called-for pair may have before the penetration
        term pushes them apart.
      seek_missed_boost: extra seek weight on frames where the simulation found a called-for reactor
        hand not touching (1: double).
      seek_tol_coarse, touch_overlap_coarse: `seek_tol` and `touch_overlap` [m] on a capsule table without
        fingers (the body stage), whose one hand capsule past the wrist stands in for palm and fingers:
        in the synthetic references' touches it lies from 64 mm inside the partner's part (handshake,
        10th percentile) to 80 mm outside (dance, 90th), so the body stage brings it to contact and
        the hand stage's palm and fingers close the rest.
      seek_smooth: lambda [frames^2] of contact seeking's own temporal metric (see `smooth`): lower,
        so that a hand follows the partner's through a shake (a 0.4 s pumping keeps 63 % of its
        correction at 1, 18 % at 8).
      w_finger_penetration: the penetration weight of the hand stage (:meth:`hand_objective`): a finger
        capsule inside several of the partner's capsules at once sums their pushes, and above 0.5 the
        step overshoots (measured: finger penetration then grows instead of halving).
      force_scale: [N] contact force that doubles a simulated contact pair's penetration weight.
      depth_scale: [m] simulated penetration depth that doubles it.
      max_pair_boost: cap of that extra weight, so a pair weighs at most ``1 + max_pair_boost`` (keeps
        the Eq. 11 step stable: ``gamma * w_penetration * (1 + max_pair_boost)`` should stay <= 1).
      residual_threshold: [N] reactor residual root force above which the projection term pulls.
      contact_tol: [m] a hand within this surface distance of the actor touches it.
      push_margin: [m] where an unexpected hand contact is pushed to.
      mask_threshold: [m] the Eq. 4 hand-interaction threshold.
      float_tol: [m] floating tolerance (SPEC: 5 mm).
      foot_contact_height: [m] a foot whose sole's lowest corner is below this is on the ground (as
        ``plausibility.FOOT_CONTACT_HEIGHT``).
      ground_rigid: True: ground penetration is that of each frame's deepest point and it, like
        floating, moves the frame's whole body up or down (a rigid vertical translation; a sample sunk
        as a whole is lifted without bending its legs); False: every sole corner and ground capsule
        below z = 0 is pushed up on its own (through the Warp kernel).
      smooth: lambda [frames^2] of the temporal (H1, Sobolev) metric of each guided step: the step is
        ``-gamma (I + lambda L)^-1 grad G`` along the frames (L the second difference with free ends,
        :func:`temporal_precondition`), still a descent direction of G; a correction at one frame
        spreads over about sqrt(lambda) frames on either side. Every term is a sum of per-frame
        violations, so the plain gradient moves frames one by one and adds frame-to-frame jitter
        that the tracker cannot follow (a jittered sample falls). 0: the plain gradient (Eq. 11).
      inner_steps: K > 1: each guided step descends G in K such steps of size gamma (the terms,
        bones included, balance each other). With K > 1 or smoothing the Eq. 11 step lands on the
        result: the objective is then ``|X - X_K|^2 / (2 gamma)``; with neither it is G itself.
      backend: ``warp`` (the Warp kernels) or ``torch`` (the reference implementation).
      threads: parallel simulations of the B samples (default 1: the tracker is mostly Python, so threads
        contend for the GIL and with torch's threads; on 2 cores 2 threads made sampling 16 % slower).
    """

    gamma: float = 1.0
    start_t: int = 150
    sim_at: tuple[int, ...] = (120, 60)
    simulate: bool = True
    w_penetration: float = 0.8
    w_hand_pull: float = 0.05
    w_hand_push: float = 0.2
    w_ground: float = 0.5
    w_floating: float = 0.1
    w_skating: float = 1.0
    w_projection: float = 0.3
    w_bones: float = 0.3
    w_finger_penetration: float = 0.5
    w_seek: float = 0.5
    w_finger_seek: float = 0.22
    seek_start_t: int = 300
    seek_tol: float = 0.005
    seek_reach: float = 0.35
    seek_approach: float = 1.0
    approach_clearance: float = 0.1
    touch_overlap: float = 0.01
    seek_missed_boost: float = 1.0
    seek_smooth: float = 1.0
    seek_tol_coarse: float = 0.0
    touch_overlap_coarse: float = 0.05
    force_scale: float = 100.0
    depth_scale: float = 0.01
    max_pair_boost: float = 0.25
    residual_threshold: float = 100.0
    contact_tol: float = 0.01
    push_margin: float = 0.02
    mask_threshold: float = DEFAULT_THRESHOLD
    float_tol: float = 0.005
    foot_contact_height: float = 0.01
    ground_rigid: bool = True
    smooth: float = 8.0
    inner_steps: int = 1
    backend: Literal["warp", "torch"] = "warp"
    threads: int = 1

    def __post_init__(self) -> None:
        for name in ("gamma", *(f"w_{k}" for k in WEIGHT_NAMES)):
            v = getattr(self, name)
            if not np.isfinite(v) or v < 0:
                raise InputError(f"contact guidance: {name} must be a finite number >= 0, got {v}")
        for name in ("force_scale", "depth_scale", "residual_threshold", "max_pair_boost"):
            if not getattr(self, name) > 0:
                raise InputError(f"contact guidance: {name} must be > 0, got {getattr(self, name)}")
        if self.backend not in ("warp", "torch"):
            raise InputError(f"contact guidance: backend must be 'warp' or 'torch', got {self.backend!r}")
        for name in ("seek_tol", "seek_reach", "seek_approach", "approach_clearance", "touch_overlap",
                     "seek_missed_boost", "seek_smooth", "seek_tol_coarse", "touch_overlap_coarse"):
            v = getattr(self, name)
            if not np.isfinite(v) or v < 0:
                raise InputError(f"contact guidance: {name} must be a finite number >= 0, got {v}")
        if any(int(s) != s or s < 0 for s in self.sim_at) or self.start_t < 0 or self.seek_start_t < 0:
            raise InputError(f"contact guidance: start_t, seek_start_t and sim_at must be steps >= 0, got "
                             f"{self.start_t}, {self.seek_start_t}, {self.sim_at}")
        object.__setattr__(self, "sim_at", tuple(sorted({int(s) for s in self.sim_at}, reverse=True)))
        if not (np.isfinite(self.smooth) and self.smooth >= 0):
            raise InputError(f"contact guidance: smooth must be a finite number >= 0, got {self.smooth}")
        if self.threads < 1 or self.inner_steps < 1:
            raise InputError(f"contact guidance: threads and inner_steps must be >= 1, got {self.threads}, "
                             f"{self.inner_steps}")

    @classmethod
    def from_weights(cls, weights: Mapping[str, float] | None = None, **kwargs) -> ContactGuidanceConfig:
        """A config with term weights given by name (``{"penetration": 0.8, "skating": 0}``)."""
        weights = dict(weights or {})
        bad = sorted(set(weights) - set(WEIGHT_NAMES))
        if bad:
            raise InputError(f"contact guidance: unknown weight(s) {bad}; the terms are "
                             f"{', '.join(WEIGHT_NAMES)}")
        return cls(**kwargs, **{f"w_{k}": float(v) for k, v in weights.items()})

    @property
    def weights(self) -> dict[str, float]:
        return {k: getattr(self, f"w_{k}") for k in WEIGHT_NAMES}

    @property
    def active(self) -> bool:
        """False where the term cannot change anything (gamma or every weight zero)."""
        return self.gamma > 0 and any(w > 0 for w in self.weights.values())


@dataclasses.dataclass(frozen=True)
class ContactFeedback:
    """Contact statistics of one window, from the simulation (or from the capsules).

    Attributes:
      pair_weight: (B, W, Ca, Cb) extra penetration weight of actor x reactor capsule pairs the
        simulation found in contact (``force / force_scale + depth / depth_scale``, capped at
        ``max_pair_boost``), 0 elsewhere.
      hand_contact: (B, W, 2) bool, the reactor's (left, right) hand touches the actor.
      residual: (B, W) reactor residual root force [N] (0 without a simulation).
      reactor_sim_w: (B, W, J_B, 3) simulated reactor body joints, world [m]; None without a simulation.
      valid: (B, W) bool, frames where the simulation is stable and tracked (no fall).
      t: the denoising step the statistics were made at.
      simulated: whether they come from MuJoCo.
      foot_contact: (B, W, 2) bool, the reactor's (left, right) sole stands on the floor in the
        simulation; None: no simulation.
    """

    pair_weight: Tensor
    hand_contact: Tensor
    residual: Tensor
    reactor_sim_w: Tensor | None
    valid: Tensor
    t: int
    simulated: bool
    foot_contact: Tensor | None = None


Simulator = Callable[[np.ndarray, np.ndarray, Skeleton, float], object]


def _track(actor_w: np.ndarray, reactor_w: np.ndarray, skeleton: Skeleton, fps: float):
    from remos_sim.physics.tracker import track_arrays

    return track_arrays([actor_w, reactor_w], skeleton, fps)


class ContactGuidance:
    """The contact-feedback guidance term (see the module doc); a :class:`~remos_sim.guidance.GuidanceTerm`.

    Holds the statistics of the last simulation between denoising steps: of the whole clip in fused
    sampling (:meth:`observe`), of each window in chained sampling; a new sampling run
    (:meth:`reset`, or the step t rising again) starts afresh. `simulator` (tests, other engines)
    replaces MuJoCo tracking: ``simulator(actor_w (W, J_B, 3), reactor_w (W, J_B, 3), skeleton, fps)``
    returns an object with the fields of :class:`remos_sim.physics.tracker.TrackResult` that are read
    here (``sim_positions``, ``residual_wrench``, ``contacts``, ``unstable_frame``, ``input_positions``).
    `plan` (:class:`~remos_sim.guidance.seek.TouchPlan`, over the clip's frames) turns on contact
    seeking: the pairs it calls for are pulled together, their own overlap is allowed, and the hand
    push follows it instead of the Eq. 4 mask of the estimate itself.
    """

    name = "contact"

    def __init__(
        self, config: ContactGuidanceConfig | None = None, *, simulator: Simulator | None = None,
        plan: TouchPlan | None = None,
    ) -> None:
        self.config = config or ContactGuidanceConfig()
        self.plan = plan if plan is not None and len(plan.pairs) else None
        self._groups: dict[tuple, SeekGroups] = {}
        self.gamma = self.config.gamma
        self._simulator = simulator or _track
        self._state: dict[tuple[int, int], dict] = {}  # per window (chained sampling)
        self._clip: dict | None = None  # of the whole clip (fused sampling, :meth:`observe`)
        self._soles: dict[tuple, TorchSoles] = {}
        self._lock = threading.Lock()
        self.sim_calls = 0  # simulations run (windows x samples), for reports
        self.sim_seconds = 0.0

    # The terms ------------------------------------------------------------------------------------

    def _mod(self):
        if self.config.backend == "warp":
            from remos_sim.guidance import warp_kernels

            return warp_kernels
        return capsule_terms

    def reference_soles(self, actor_w: Tensor, skeleton: Skeleton) -> TorchSoles:
        """The sole model the reactor's ground terms use: that of the humanoid ``track`` builds for the
        actor of this window (``sole_model(person_geometry(skeleton, actor))``: the reference person's
        ankle height above the sole and foot length), held fixed (no gradient). Taken from the actor,
        not from the sample, so that a sample sinking or floating as a whole is not absorbed into its
        own sole height (physics notes, "the offset caveat"). Cached per actor window."""
        from remos_sim.physics.ground import sole_model
        from remos_sim.physics.mjcf import person_geometry

        a = actor_w.detach()
        while a.ndim > 3:  # the first sample's window: the actor is shared by the samples
            a = a[0]
        if a.ndim != 3 or a.shape[0] == 0:
            raise InputError(f"contact guidance: actor joints must be (..., W, J, 3), got {tuple(actor_w.shape)}")
        a = a.cpu().double().numpy()
        key = (skeleton.name, str(actor_w.device), a.shape, hash(a.tobytes()))
        with self._lock:
            hit = self._soles.get(key)
        if hit is None:
            hit = TorchSoles.from_sole_model(sole_model(person_geometry(skeleton, a)), skeleton, actor_w.device)
            with self._lock:
                if len(self._soles) > 64:
                    self._soles.clear()
                self._soles[key] = hit
        return hit

    def seek_groups(self, skeleton: Skeleton, device) -> SeekGroups:
        """The capsule groups of the plan's pairs on `skeleton`'s capsule table (cached)."""
        key = (skeleton.name, skeleton.num_joints, str(device))
        if key not in self._groups:
            self._groups[key] = SeekGroups.build(self.plan.pairs, body_capsules(skeleton), device)
        return self._groups[key]

    def plan_window(self, start: int, length: int, device) -> Tensor | None:
        """(1, W, P) the plan's weights over frames ``[start, start + W)``; None without a plan."""
        if self.plan is None:
            return None
        return torch.as_tensor(self.plan.window(int(start), int(length)), device=device)[None]

    def terms(
        self, reactor_w: Tensor, actor_w: Tensor, skeleton: Skeleton, feedback: ContactFeedback | None = None,
        soles: TorchSoles | None = None, plan: Tensor | None = None,
    ) -> dict[str, Tensor]:
        """The unweighted terms of G, each a scalar (summed over samples and frames) [m^2].

        Args:
          reactor_w, actor_w: (B, W, J_B, 3) world body joints [m] (`actor_w` may broadcast).
          skeleton: the body skeleton of both.
          feedback: contact statistics; None: from the capsules (kinematic).
          soles: the reactor's sole model; None: :meth:`reference_soles` of the actor.
          plan: (1, W, P) the touch plan's weights of these frames (:meth:`plan_window`); None: no
            seeking, the hand pull and push follow the Eq. 4 mask of the estimate.
        """
        cfg, mod = self.config, self._mod()
        caps = _capsules(skeleton, reactor_w.device)
        r = caps.radius
        eb0, eb1 = caps.endpoints(reactor_w)
        ea0, ea1 = caps.endpoints(actor_w.detach())
        ea0, ea1 = ea0.expand_as(eb0), ea1.expand_as(eb1)
        out: dict[str, Tensor] = {}
        sd = mod.pair_signed_distance(ea0, ea1, r, eb0, eb1, r)  # (B, W, Ca, Cb) [m]
        d_hand = capsule_terms.hand_partner_distance(sd, caps.hands, hands_first=False)  # (B, W, 2)
        if feedback is None:  # kinematic statistics: every overlap weighs 1, hands touch within contact_tol
            w_pair = None
            touch = d_hand.detach() < cfg.contact_tol
        else:
            w_pair = 1.0 + feedback.pair_weight.to(eb0)
            touch = feedback.hand_contact.to(d_hand.device)
        if plan is None:
            depth = torch.relu(-sd)
            # Hand consistency (Eq. 4 masks against the contacts).
            with torch.no_grad():
                expect = hand_interaction(reactor_w, actor_w.expand_as(reactor_w), skeleton, cfg.mask_threshold)
            out["seek"] = sd.new_zeros(())
        else:  # contact seeking: the plan says which parts touch, and allows their own overlap
            groups = self.seek_groups(skeleton, sd.device)
            plan = plan.to(sd)
            fine = skeleton.has_hands  # palm and finger capsules (the hand stage)
            tol = cfg.seek_tol if fine else cfg.seek_tol_coarse
            allow = cfg.touch_overlap if fine else cfg.touch_overlap_coarse
            depth = torch.relu(-sd - seek.overlap_allowance(plan, groups, sd.shape[-2:], allow))
            expect = seek.expected_hands(plan, groups).expand_as(touch)
            boost = plan
            if feedback is not None and feedback.simulated:  # called for, and missed in the simulation
                missed = ~feedback.hand_contact.to(sd.device)
                side = torch.as_tensor(groups.reactor_hand, device=sd.device)
                hit = (side >= 0) & missed[..., side.clamp(min=0)]
                boost = plan * (1.0 + cfg.seek_missed_boost * hit.to(sd.dtype))
            sd_body = room = None
            approach = cfg.seek_approach > cfg.seek_reach
            if not fine and (approach or any(h < 0 for h in groups.reactor_hand)):
                eb0r, eb1r = caps.endpoints(_rigid_xy(reactor_w))
                sd_body = mod.pair_signed_distance(ea0, ea1, r, eb0r, eb1r, r)
            if not fine and approach:
                trunk = caps.trunk.to(sd.device)
                room = torch.relu(sd.detach()[..., trunk, :][..., trunk].amin((-1, -2)) - cfg.approach_clearance)
            out["seek"] = seek.seek_energy(sd, boost, groups, tol=tol, per_capsule=fine, reach=cfg.seek_reach,
                                           approach=cfg.seek_approach, room=room, sd_body=sd_body,
                                           wrt=None if fine or not reactor_w.requires_grad else reactor_w)
        pen = depth**2 if w_pair is None else w_pair * depth**2
        out["penetration"] = 0.5 * pen.sum()
        pull = (expect & ~touch).to(d_hand.dtype) if plan is None else torch.zeros_like(d_hand)
        push = (~expect & touch).to(d_hand.dtype)
        out["hand_pull"] = 0.5 * (pull * torch.relu(d_hand) ** 2).sum()
        out["hand_push"] = 0.5 * (push * torch.relu(cfg.push_margin - d_hand) ** 2).sum()
        # Ground, floating, skating of the reactor, on what MuJoCo collides with the floor: the box soles
        # (posed from ankle and toe, the sole model fixed) and the ground-colliding capsules.
        if soles is None:
            soles = self.reference_soles(actor_w, skeleton)
        if cfg.ground_rigid:
            xg = _rigid_height(reactor_w)
            g0, g1, g_r = capsule_terms.ground_geometry(*caps.endpoints(xg), r, xg, soles)
        else:
            g0, g1, g_r = capsule_terms.ground_geometry(eb0, eb1, r, reactor_w, soles)
        g_pen, g_float = mod.ground_terms(g0, g1, g_r, float_tol=cfg.float_tol, power=2.0)
        if cfg.ground_rigid:  # the frame's deepest point, lifting the frame as a whole
            lowest = (torch.minimum(g0[..., 2], g1[..., 2]) - g_r).amin(-1)
            g_pen = torch.relu(-lowest) ** 2
        out["ground"] = 0.5 * g_pen.sum()
        out["floating"] = 0.5 * g_float.sum()
        # Skating: foot locking. Each foot on the ground (its sole below the contact height, or planted by
        # the simulation) is pulled to its mean place over that run of contact frames, so one step shrinks
        # every slide of the run alike (a penalty on the frame-to-frame slide itself would move only the
        # run's ends: its gradient is the slide's second difference).
        feet = capsule_terms.foot_points(reactor_w, soles)  # (B, W, 2, 3)
        down = feet[..., 2] < cfg.foot_contact_height  # (B, W, 2), no gradient
        if feedback is not None and feedback.foot_contact is not None:
            down = down | feedback.foot_contact.to(feet.device)
        xy = feet[..., :2]
        target = capsule_terms.run_means(xy.detach(), down)
        out["skating"] = 0.5 * (down[..., None] * (xy - target) ** 2).sum()
        # Projection toward the simulated pose where tracking needed a large residual force.
        if feedback is not None and feedback.reactor_sim_w is not None:
            thr = cfg.residual_threshold
            c = ((feedback.residual.to(eb0) - thr) / thr).clamp(0.0, 1.0) * feedback.valid.to(eb0)
            diff = reactor_w.to(eb0) - feedback.reactor_sim_w.to(eb0)
            out["projection"] = 0.5 * (c[..., None, None] * diff**2).sum()
        else:
            out["projection"] = eb0.new_zeros(())
        bones = torch.as_tensor(skeleton.bones, device=reactor_w.device)
        length = (reactor_w[..., bones[:, 1], :] - reactor_w[..., bones[:, 0], :]).to(eb0).norm(dim=-1)
        out["bones"] = 0.5 * ((length - length.detach().mean(-2, keepdim=True)) ** 2).sum()
        return out

    def energy(self, reactor_w: Tensor, actor_w: Tensor, skeleton: Skeleton,
               feedback: ContactFeedback | None = None, soles: TorchSoles | None = None,
               weights: Mapping[str, float] | None = None, plan: Tensor | None = None) -> Tensor:
        """G = sum of weighted terms, a scalar [m^2]; see :meth:`terms` (`weights`: the config's)."""
        return sum(self.energy_parts(reactor_w, actor_w, skeleton, feedback, soles, weights, plan))

    def energy_parts(self, reactor_w: Tensor, actor_w: Tensor, skeleton: Skeleton,
                     feedback: ContactFeedback | None = None, soles: TorchSoles | None = None,
                     weights: Mapping[str, float] | None = None, plan: Tensor | None = None
                     ) -> tuple[Tensor, Tensor]:
        """(G without contact seeking, the contact-seeking part of G), scalars [m^2]: the guided step
        takes the two in their own temporal metrics (``smooth``, ``seek_smooth``)."""
        terms = self.terms(reactor_w, actor_w, skeleton, feedback, soles, plan)
        weights = self.config.weights if weights is None else weights
        zero = 0.0 * reactor_w.sum()
        main = sum(weights[k] * v for k, v in terms.items() if weights.get(k, 0) > 0 and k != "seek") + zero
        return main, weights["seek"] * terms["seek"] + zero

    # Statistics -----------------------------------------------------------------------------------

    def simulate(self, reactor_w: Tensor, actor_w: Tensor, skeleton: Skeleton, fps: float, t: int = -1
                 ) -> ContactFeedback:
        """Tracks each of the B (reactor, actor) windows in MuJoCo and reads its contact statistics.

        Args:
          reactor_w, actor_w: (B, W, J_B, 3) world body joints [m]; skeleton: their body skeleton.
        """
        import time

        cfg = self.config
        caps = body_capsules(skeleton)
        index = {n: i for i, n in enumerate(caps.names)}
        hands = _capsules(skeleton, "cpu").hands
        side_of = {int(c): s for s in (0, 1) for c in hands[s]}
        R = reactor_w.detach().cpu().double().numpy()
        A = actor_w.detach().expand_as(reactor_w).cpu().double().numpy()
        B, W = R.shape[:2]
        C = len(caps)
        t0 = time.perf_counter()
        run = lambda b: self._simulator(A[b], R[b], skeleton, fps)  # noqa: E731
        if cfg.threads > 1 and B > 1:
            with ThreadPoolExecutor(max_workers=cfg.threads) as ex:
                results = list(ex.map(run, range(B)))
        else:
            results = [run(b) for b in range(B)]
        self.sim_calls += B
        self.sim_seconds += time.perf_counter() - t0
        pair_w = np.zeros((B, W, C, C))
        hand = np.zeros((B, W, 2), dtype=bool)
        foot = np.zeros((B, W, 2), dtype=bool)
        feet = {index[f"{side}_foot"]: k for k, side in enumerate(("left", "right"))}
        residual = np.zeros((B, W))
        sim = np.zeros((B, W, skeleton.num_joints, 3))
        valid = np.ones((B, W), dtype=bool)
        for b, res in enumerate(results):
            sim[b] = res.sim_positions[1]
            residual[b] = np.linalg.norm(res.residual_wrench[1, :, :3], axis=-1)
            if res.unstable_frame >= 0:
                valid[b, res.unstable_frame:] = False
            dev = np.linalg.norm(res.sim_positions[1] - res.input_positions[1], axis=-1).mean(-1)
            valid[b] &= dev < 0.5  # a fall: the simulated pose is no target
            rec = res.contacts
            for n, p1, p2, depth, force in zip(rec.frame, rec.part1, rec.part2, rec.depth, rec.force,
                                               strict=True):
                if str(p2) == "ground":  # a sole on the floor counts as its foot capsule
                    ib = _person_capsule(str(p1), "reactor", index)
                    if ib in feet and valid[b, n]:
                        foot[b, n, feet[ib]] = True
                    continue
                ia = _person_capsule(str(p1), "actor", index)
                ib = _person_capsule(str(p2), "reactor", index)
                if ia is None or ib is None or not valid[b, n]:
                    continue
                pair_w[b, n, ia, ib] += max(float(force), 0.0) / cfg.force_scale
                pair_w[b, n, ia, ib] += max(float(depth), 0.0) / cfg.depth_scale
                if ib in side_of:  # near contacts count: on the body humanoid one capsule stands for the
                    hand[b, n, side_of[ib]] = True  # hand, and its fingers would close a 1 cm gap
        np.minimum(pair_w, cfg.max_pair_boost, out=pair_w)  # an unstable contact's force is no weight
        dev = reactor_w.device
        return ContactFeedback(
            pair_weight=torch.as_tensor(pair_w, device=dev), hand_contact=torch.as_tensor(hand, device=dev),
            residual=torch.as_tensor(residual, device=dev), reactor_sim_w=torch.as_tensor(sim, device=dev),
            valid=torch.as_tensor(valid, device=dev), t=t, simulated=True,
            foot_contact=torch.as_tensor(foot, device=dev),
        )

    # The GuidanceTerm protocol ---------------------------------------------------------------------

    def reset(self) -> None:
        """Forget the statistics of every window and of the clip (the sampler does this at the start of
        every run; a run over a window also starts afresh where the step t rises again)."""
        with self._lock:
            self._state.clear()
            self._clip = None

    def observe(self, clip: ClipEstimate) -> None:
        """Fused sampling: simulates the whole clip's body estimate at the steps of `sim_at` (one
        simulation per sample over all N frames, the same run the physical metrics make of the result,
        instead of one per window that starts from rest); the window objectives then read their frames
        of it. The hand stage is not simulated (the humanoids track the body)."""
        cfg = self.config
        if clip.stage == "hands" or not cfg.simulate or not cfg.active or clip.t > cfg.start_t:
            return
        sk = body_skeleton(clip.skeleton)
        J_B = sk.num_joints
        with self._lock:
            st = self._clip
            if st is None or clip.t > st["last_t"]:
                st = self._clip = {"last_t": clip.t, "done": set(), "feedback": None}
            st["last_t"] = clip.t
            due = [s for s in cfg.sim_at if clip.t <= s and s not in st["done"]]
            st["done"].update(due)
        if due:
            st["feedback"] = self.simulate(clip.reactor_w[..., :J_B, :], clip.actor_w[None, :, :J_B, :], sk,
                                           clip.fps, clip.t)

    def _clip_window(self, ctx, step: int, W: int) -> ContactFeedback | None:
        """Window `ctx`'s frames of the clip statistics observed at this step (None: none observed)."""
        with self._lock:
            st = self._clip
        if st is None or st["last_t"] != step or st["feedback"] is None:
            return None
        fb: ContactFeedback = st["feedback"]
        sl = slice(int(ctx.start), int(ctx.start) + W)
        sim = fb.reactor_sim_w[:, sl]
        if ctx.yaw is not None:  # into the term's world: the real one turned by -yaw
            sim = rotate_z(sim, -ctx.yaw.to(sim))
        return dataclasses.replace(
            fb, pair_weight=fb.pair_weight[:, sl], hand_contact=fb.hand_contact[:, sl], residual=fb.residual[:, sl],
            reactor_sim_w=sim, valid=fb.valid[:, sl],
            foot_contact=None if fb.foot_contact is None else fb.foot_contact[:, sl])

    def feedback_for(self, key: tuple[int, int], reactor_w: Tensor, actor_w: Tensor, skeleton: Skeleton,
                     fps: float, t: int) -> ContactFeedback | None:
        """The statistics to use at step t for window `key`: refreshed at the steps of `sim_at`."""
        cfg = self.config
        if not cfg.simulate:
            return None  # the kinematic statistics are made fresh at every step
        with self._lock:
            st = self._state.get(key)
            if st is None or t > st["last_t"]:  # a new run over this window
                st = {"last_t": t, "done": set(), "feedback": None}
                self._state[key] = st
            st["last_t"] = t
            due = [s for s in cfg.sim_at if t <= s and s not in st["done"]]
            st["done"].update(due)
        if due:
            fb = self.simulate(reactor_w, actor_w, skeleton, fps, t)
            with self._lock:
                st["feedback"] = fb
        return st["feedback"]

    def objective(self, reactor_body: Tensor, ctx, t: Tensor) -> Tensor:
        """G of the (B, W, J_B, 3) normalized reactor body estimate [m] (Eq. 11 takes its gradient)."""
        step = int(t.max()) if t.numel() else 0
        zero = 0.0 * reactor_body.sum()
        weights = self.weights_at(step)
        if weights is None:
            return zero
        sk = body_skeleton(ctx.skeleton)
        J_B = reactor_body.shape[-2]
        if J_B != sk.num_joints:
            raise InputError(f"contact guidance: the body estimate has {J_B} joints, skeleton "
                             f"{sk.name!r} has {sk.num_joints} body joints")
        root = ctx.root_w[..., None, :].to(reactor_body.dtype)
        reactor_w = reactor_body + root
        actor_w = ctx.actor[..., :J_B, :].to(reactor_body.dtype) + root
        W = reactor_body.shape[-3]
        fb = self._clip_window(ctx, step, W) if self.config.simulate else None
        if fb is None and step <= self.config.start_t:
            key = (int(ctx.start), int(reactor_body.shape[0]))
            fb = self.feedback_for(key, reactor_w.detach(), actor_w.detach(), sk, float(ctx.fps), step)
        actor_w = actor_w.detach()
        plan = self.plan_window(ctx.start, W, reactor_body.device)
        energy = lambda z: self.energy_parts(z, actor_w, sk, fb, weights=weights, plan=plan)  # noqa: E731
        return self._objective(reactor_w, energy).to(reactor_body.dtype) + zero

    def weights_at(self, step: int) -> dict[str, float] | None:
        """The term weights at denoising step `step`: all of them at t <= start_t, contact seeking alone
        at start_t < t <= seek_start_t (where there is a plan), None (no guidance) above."""
        cfg = self.config
        if not cfg.active:
            return None
        if step <= cfg.start_t:
            return cfg.weights
        if self.plan is not None and step <= cfg.seek_start_t and (cfg.w_seek > 0 or cfg.w_finger_seek > 0):
            keep = ("seek", "finger_seek", "penetration", "finger_penetration")
            return {k: (v if k in keep else 0.0) for k, v in cfg.weights.items()}
        return None

    def descend(self, reactor_w: Tensor, actor_w: Tensor, skeleton: Skeleton,
                feedback: ContactFeedback | None = None, steps: int | None = None) -> Tensor:
        """`steps` (default `inner_steps`) guided steps of size gamma on G from the (B, W, J_B, 3) world
        `reactor_w` [m], each in the temporal metric of `smooth` (no graph)."""
        return self._descend(reactor_w, lambda z: self.energy_parts(z, actor_w, skeleton, feedback), steps)

    def _descend(self, x: Tensor, energy: Callable[[Tensor], tuple[Tensor, Tensor]],
                 steps: int | None = None) -> Tensor:
        cfg = self.config
        x = x.detach()
        for _ in range(steps or cfg.inner_steps):
            with torch.enable_grad():
                z = x.clone().requires_grad_(True)
                main, seek_part = energy(z)
                (g,) = torch.autograd.grad(main, z, retain_graph=True)
                (g_seek,) = torch.autograd.grad(seek_part, z)
            step = temporal_precondition(g.to(x.dtype), cfg.smooth)
            step = step + temporal_precondition(g_seek.to(x.dtype), cfg.seek_smooth)
            x = x - self.gamma * step
        return x

    def _objective(self, x: Tensor, energy: Callable[[Tensor], tuple[Tensor, Tensor]]) -> Tensor:
        """What Eq. 11 differentiates: G itself (plain gradient, one step), or the squared distance to
        the estimate the guided steps land on, so that the hook's step ends there."""
        cfg = self.config
        if cfg.smooth == 0 and cfg.seek_smooth == 0 and cfg.inner_steps == 1:
            return sum(energy(x))
        target = self._descend(x, energy)
        return ((x - target) ** 2).sum() / (2.0 * self.gamma)

    def hand_objective(self, reactor_hands: Tensor, reactor_body: Tensor, ctx, t: Tensor) -> Tensor:
        """G for the hand stage: the (B, W, J_H, 3) finger estimate (relative to their wrists, Sec. 5.1)
        with the generated (B, W, J_B, 3) normalized body held fixed.

        The kinematic terms on the full capsule table (palms and finger phalanges): finger penetration
        into the actor, the hand pull/push of the masks, fingers below the ground. The simulation
        statistics of the body stage do not apply (the humanoids track the body).
        """
        step = int(t.max()) if t.numel() else 0
        zero = 0.0 * reactor_hands.sum()
        sk = ctx.skeleton
        weights = self.weights_at(step)
        if weights is None or not sk.has_hands or step > self.config.start_t:  # fingers close late: from start_t
            return zero
        body_skeleton(sk)  # checks that the body joints come first
        body = reactor_body.detach().to(reactor_hands.dtype)
        root = ctx.root_w[..., None, :].to(reactor_hands.dtype)
        actor_w = fingers_from_wrist(ctx.actor.to(reactor_hands.dtype), sk) + root

        weights = {**weights, "penetration": weights["finger_penetration"], "seek": weights["finger_seek"]}
        plan = self.plan_window(ctx.start, reactor_hands.shape[-3], reactor_hands.device)

        def energy(hands: Tensor) -> tuple[Tensor, Tensor]:
            reactor_w = fingers_from_wrist(torch.cat([body, hands], dim=-2), sk) + root
            return self.energy_parts(reactor_w, actor_w, sk, None, weights=weights, plan=plan)

        return self._objective(reactor_hands, energy).to(reactor_hands.dtype) + zero


_PRECONDITIONERS: dict[tuple, Tensor] = {}


def temporal_precondition(g: Tensor, smooth: float) -> Tensor:
    """(..., W, J, 3) per-frame gradients in the temporal H1 metric: ``(I + smooth L)^-1 g`` along the W
    frames, L the path graph's Laplacian (the second difference, free ends: a constant passes
    unchanged). ``I + smooth L`` is symmetric positive definite, so the result is a descent direction
    wherever g is not zero; ``smooth`` = 0 returns g."""
    if smooth == 0:
        return g
    W = g.shape[-3]
    key = (W, float(smooth), g.dtype, str(g.device))
    K = _PRECONDITIONERS.get(key)
    if K is None:
        lap = torch.zeros(W, W, dtype=torch.float64)
        i = torch.arange(W - 1)
        lap[i, i + 1] = lap[i + 1, i] = -1.0
        lap -= torch.diag(lap.sum(1))
        K = torch.linalg.inv(torch.eye(W, dtype=torch.float64) + smooth * lap).to(g.dtype).to(g.device)
        _PRECONDITIONERS[key] = K
    return torch.einsum("nm,...mjc->...njc", K, g)


def _rigid_xy(x: Tensor) -> Tensor:
    """x (..., W, J, 3) [m] with the same values, differentiable only in each frame's rigid horizontal
    translation (the gradient of every joint's x and y is the sum over its frame), as
    :func:`_rigid_height` does for the height."""
    xy = x[..., :2]
    m = xy.sum(-2, keepdim=True)
    return torch.cat([xy.detach() + (m - m.detach()), x[..., 2:].detach()], dim=-1)


def _rigid_height(x: Tensor) -> Tensor:
    """x (..., W, J, 3) [m] with the same values, but the gradient of each joint's height replaced by the
    sum over its frame: an Eq. 11 step then moves every frame up or down as a whole (a rigid vertical
    translation by the frame's total height gradient), not the lowest joints alone."""
    z = x[..., 2:3]
    m = z.sum(-2, keepdim=True)
    zr = z.detach() + (m - m.detach())
    return torch.cat([x[..., :2], zr], dim=-1)


def _person_capsule(part: str, person: str, index: dict[str, int]) -> int | None:
    """The capsule index of ``person:<capsule>`` (a foot's sole counts as its foot); None otherwise."""
    who, _, name = part.partition(":")
    if who != person:
        return None
    return index.get(name)


_CAPS: dict[tuple[str, str], TorchCapsules] = {}


def _capsules(skeleton: Skeleton, device) -> TorchCapsules:
    key = (skeleton.name + "/" + ",".join(skeleton.joint_names), str(device))
    if key not in _CAPS:
        _CAPS[key] = TorchCapsules.from_skeleton(skeleton, device=device)
    return _CAPS[key]


def contact_terms(config: ContactGuidanceConfig | None = None, **kwargs) -> list[ContactGuidance]:
    """The guidance terms for `synthesize`: ``[ContactGuidance]``, or ``[]`` where it is inactive
    (zero weights), so that zero weights sample exactly as without guidance."""
    term = ContactGuidance(config, **kwargs)
    return [term] if term.config.active else []
