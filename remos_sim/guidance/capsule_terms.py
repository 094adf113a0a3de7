"""Differentiable contact terms between two persons' body capsules: the plain torch reference.

The Warp kernels in :mod:`remos_sim.guidance.warp_kernels` compute the same terms with the same
signatures; the tests hold them to this module. Everything here runs in float64.

Capsules come from :func:`remos_sim.capsules.body_capsules` (the table the MJCF builder uses), so a
penetration here is a penetration of the simulated humanoids' geoms. A capsule is the set of points
within its radius of a segment ``e0 -> e1``; the end points are affine in the joint positions
(:meth:`TorchCapsules.endpoints`), so gradients reach the joints.

Gradients of distances: the distance between two segments is a minimum over the closest-point
parameters (s, t) in [0, 1]^2. By the envelope theorem its gradient is the gradient of
``|p(s) - q(t)|`` with (s, t) held at the minimizer, so (s, t) are found without gradient and the
distance is then a smooth function of the end points. The same holds for every argmin below (the
lowest capsule of a frame, the nearest partner capsule of a hand).

Distances use ``sqrt(|d|^2 + EPS_DIST2)``: finite gradients where two axes cross exactly, at a
value error below 1e-7 m.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import torch

from remos_sim.capsules import body_capsules
from remos_sim.skeleton import Skeleton

EPS_DIST2 = 1e-14  # [m^2] added under the square root of every distance
EPS_LEN2 = 1e-18  # [m^2] a segment shorter than 1e-9 m is a point
EPS_PARALLEL = 1e-12  # relative: 1 - cos^2(angle) below this means parallel axes
TRUNK_PARTS = ("torso", "head", "leg")  # TorchCapsules.trunk


@dataclasses.dataclass(frozen=True)
class TorchCapsules:
    """The capsule table of a skeleton as tensors, plus the groups the contact terms need.

    Attributes:
      skeleton: the skeleton the table belongs to.
      a, b: (C,) int64 joint indices spanning each capsule's bone.
      s0, s1: (C,) float64 positions of the segment ends along the bone.
      radius: (C,) float64 capsule radii [m].
      feet: (F,) int64 indices of the foot capsules (part ``foot``), left first.
      hands: (2, H) int64 indices of each hand's capsules (part ``hand``/``finger``), padded by
        repeating the last index; row 0 is the left hand, row 1 the right.
      trunk: (T,) int64 indices of the trunk capsules (parts ``torso``, ``head``, ``leg``): where two
        persons' bodies, not their limbs' ends, meet.
      part: (C,) part name of each capsule.
    """

    skeleton: Skeleton
    a: torch.Tensor
    b: torch.Tensor
    s0: torch.Tensor
    s1: torch.Tensor
    radius: torch.Tensor
    feet: torch.Tensor
    hands: torch.Tensor
    trunk: torch.Tensor
    part: tuple[str, ...]

    @classmethod
    def from_skeleton(cls, skeleton: Skeleton, device: torch.device | str = "cpu") -> TorchCapsules:
        caps = body_capsules(skeleton)
        sides = _hand_groups(skeleton, caps)
        width = max(len(g) for g in sides)
        hands = [g + [g[-1]] * (width - len(g)) for g in sides]
        t = lambda v, dt: torch.as_tensor(np.asarray(v), dtype=dt, device=device)  # noqa: E731
        return cls(
            skeleton=skeleton,
            a=t(caps.a, torch.int64),
            b=t(caps.b, torch.int64),
            s0=t(caps.s0, torch.float64),
            s1=t(caps.s1, torch.float64),
            radius=t(caps.radius, torch.float64),
            feet=t([i for i, p in enumerate(caps.part) if p == "foot"], torch.int64),
            hands=t(hands, torch.int64),
            trunk=t([i for i, p in enumerate(caps.part) if p in TRUNK_PARTS], torch.int64),
            part=caps.part,
        )

    def __len__(self) -> int:
        return int(self.a.shape[0])

    def endpoints(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Capsule end points (..., C, 3), (..., C, 3) [m] from joint positions (..., J, 3) [m]."""
        x = x.to(torch.float64)
        xa, xb = x[..., self.a, :], x[..., self.b, :]
        d = xb - xa
        return xa + self.s0[:, None] * d, xa + self.s1[:, None] * d


def _hand_groups(skeleton: Skeleton, caps) -> list[list[int]]:
    """Capsule indices of the (left, right) hand: palm/hand capsule and fingers, by their joints."""
    left_w, right_w = skeleton.wrists
    groups: list[list[int]] = [[], []]
    for i, part in enumerate(caps.part):
        if part not in ("hand", "finger"):
            continue
        j = int(caps.b[i])
        while j >= 0 and j not in (left_w, right_w):
            j = skeleton.parents[j]
        if j < 0:  # a hand capsule that ends at the wrist (no fingers): its bone's child is the wrist
            j = int(caps.b[i])
        groups[0 if j == left_w else 1].append(i)
    for side, g in zip(("left", "right"), groups, strict=True):
        if not g:  # a skeleton whose table has no hand capsule: the forearm capsule ending at the wrist
            w = skeleton.wrists[0 if side == "left" else 1]
            g.extend(i for i in range(len(caps)) if int(caps.b[i]) == w)
        if not g:
            raise ValueError(f"skeleton {skeleton.name!r}: no capsule ends at the {side} wrist")
    return groups


# Segment closest points ---------------------------------------------------------------------------


@torch.no_grad()
def segment_closest_params(
    p0: torch.Tensor, p1: torch.Tensor, q0: torch.Tensor, q1: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor]:
    """Parameters (s, t) in [0, 1] of the closest points ``p0 + s (p1 - p0)`` and ``q0 + t (q1 - q0)``.

    Ericson, Real-Time Collision Detection, 5.1.9, vectorized; robust for zero-length segments and
    parallel axes (where the closest pair is not unique, one valid pair is returned).

    Args:
      p0, p1, q0, q1: (..., 3) segment end points [m] (broadcast against each other).
    Returns:
      s, t: (...,) float64.
    """
    d1, d2 = p1 - p0, q1 - q0
    r = p0 - q0
    a = (d1 * d1).sum(-1)
    e = (d2 * d2).sum(-1)
    f = (d2 * r).sum(-1)
    c = (d1 * r).sum(-1)
    b = (d1 * d2).sum(-1)
    a, e, f, c, b = torch.broadcast_tensors(a, e, f, c, b)
    p_point, q_point = a <= EPS_LEN2, e <= EPS_LEN2
    a_safe = torch.where(p_point, torch.ones_like(a), a)
    e_safe = torch.where(q_point, torch.ones_like(e), e)
    denom = a * e - b * b
    parallel = denom <= EPS_PARALLEL * a * e
    # General case: s on the infinite lines (0 where parallel), clamped; t from s; re-clamp.
    denom_safe = torch.where(parallel, torch.ones_like(a), denom)
    s = torch.where(parallel, torch.zeros_like(a), (b * f - c * e) / denom_safe).clamp(0.0, 1.0)
    t = (b * s + f) / e_safe
    s_lo, s_hi = (-c / a_safe).clamp(0.0, 1.0), ((b - c) / a_safe).clamp(0.0, 1.0)
    s = torch.where(t < 0.0, s_lo, torch.where(t > 1.0, s_hi, s))
    t = t.clamp(0.0, 1.0)
    # Degenerate segments.
    s = torch.where(p_point, torch.zeros_like(s), torch.where(q_point, (-c / a_safe).clamp(0.0, 1.0), s))
    t = torch.where(p_point, torch.where(q_point, torch.zeros_like(t), (f / e_safe).clamp(0.0, 1.0)),
                    torch.where(q_point, torch.zeros_like(t), t))
    return s, t


def segment_distance(p0: torch.Tensor, p1: torch.Tensor, q0: torch.Tensor, q1: torch.Tensor) -> torch.Tensor:
    """(...,) distance [m] between segments ``p0 -> p1`` and ``q0 -> q1`` ((..., 3) each, broadcast)."""
    s, t = segment_closest_params(p0, p1, q0, q1)
    d = (p0 + s[..., None] * (p1 - p0)) - (q0 + t[..., None] * (q1 - q0))
    return torch.sqrt((d * d).sum(-1) + EPS_DIST2)


# The contact terms ----------------------------------------------------------------------------------


def pair_signed_distance(
    ea0: torch.Tensor,
    ea1: torch.Tensor,
    ra: torch.Tensor,
    eb0: torch.Tensor,
    eb1: torch.Tensor,
    rb: torch.Tensor,
) -> torch.Tensor:
    """(..., Ca, Cb) surface distance [m] of every capsule pair of two persons; negative = overlap.

    Args:
      ea0, ea1: (..., Ca, 3) the first person's capsule end points [m].
      ra: (Ca,) its radii [m].
      eb0, eb1: (..., Cb, 3) the second person's capsule end points [m].
      rb: (Cb,) its radii [m].
    """
    pa0, pa1 = ea0[..., :, None, :], ea1[..., :, None, :]  # (..., Ca, 1, 3)
    pb0, pb1 = eb0[..., None, :, :], eb1[..., None, :, :]  # (..., 1, Cb, 3)
    dist = segment_distance(pa0, pa1, pb0, pb1)
    return dist - ra[:, None] - rb[None, :]


def penetration(
    ea0: torch.Tensor,
    ea1: torch.Tensor,
    ra: torch.Tensor,
    eb0: torch.Tensor,
    eb1: torch.Tensor,
    rb: torch.Tensor,
    weights: torch.Tensor | None = None,
    power: float = 1.0,
) -> torch.Tensor:
    """(...,) per-frame penetration ``sum_ij w_ij max(0, r_i + r_j - dist_ij)^power`` [m^power].

    With ``weights=None`` and ``power=1`` this is the summed penetration depth over all capsule pairs.

    Args:
      weights: (..., Ca, Cb) non-negative pair weights (broadcast), or None for ones.
      power: 1 (depth) or 2 (squared depth, smooth at contact onset).
    """
    depth = torch.relu(-pair_signed_distance(ea0, ea1, ra, eb0, eb1, rb)) ** power
    if weights is not None:
        depth = depth * weights
    return depth.sum((-1, -2))


def ground_terms(
    e0: torch.Tensor, e1: torch.Tensor, radius: torch.Tensor, float_tol: float = 0.005, power: float = 1.0
) -> tuple[torch.Tensor, torch.Tensor]:
    """Per-frame ground penetration and floating of one person's capsules over the plane z = 0.

    Args:
      e0, e1: (..., C, 3) capsule end points in the world frame [m], Z up.
      radius: (C,) radii [m].
      float_tol: [m] height of the lowest point above which a frame floats (SPEC: 5 mm).
      power: 1 (depths [m]) or 2 (squared depths [m^2]).
    Returns:
      penetration: (...,) ``sum_c max(0, -bottom_c)^power``, bottom_c the capsule's lowest z.
      floating: (...,) ``max(0, min_c bottom_c - float_tol)^power``.
    """
    bottom = torch.minimum(e0[..., 2], e1[..., 2]) - radius  # (..., C)
    return (torch.relu(-bottom) ** power).sum(-1), torch.relu(bottom.amin(-1) - float_tol) ** power



def hand_partner_distance(sd: torch.Tensor, hands: torch.Tensor, hands_first: bool = False) -> torch.Tensor:
    """(..., 2) surface distance [m] of each (left, right) hand to the nearest capsule of the partner.

    Args:
      sd: (..., Ca, Cb) pair signed distances (:func:`pair_signed_distance`).
      hands: (2, H) hand capsule indices of the person whose hands are asked about.
      hands_first: True where that person is the first (Ca) axis of `sd`, else the second (Cb).
    """
    if hands_first:
        per = sd[..., hands, :]  # (..., 2, H, Cb)
    else:
        per = sd.transpose(-1, -2)[..., hands, :]  # (..., 2, H, Ca)
    return per.amin((-1, -2))


# The soles: what the humanoid's feet touch the ground with ---------------------------------------


@dataclasses.dataclass(frozen=True)
class TorchSoles:
    """The box soles of one person (:class:`remos_sim.physics.ground.SoleModel`) as tensors, fixed.

    The MJCF humanoid stands on these boxes; the foot and shin capsules do not collide with the
    floor (:func:`remos_sim.physics.ground.ground_capsules`). The guidance's ground, floating and
    skating terms use the same geometry as the plausibility metrics and MuJoCo.

    Attributes:
      ankles, toes: (2,) int64 joint indices (left, right).
      f0: (2, 3) float64 unit rest ankle->toe direction (zero where the skeleton has no toe bone).
      corners: (2, 8, 3) float64 box corners in the ankle body frame [m].
      ground: (C,) bool, the body capsules that collide with the ground.
    """

    ankles: torch.Tensor
    toes: torch.Tensor
    f0: torch.Tensor
    corners: torch.Tensor
    ground: torch.Tensor

    @classmethod
    def from_sole_model(cls, soles, skeleton: Skeleton, device: torch.device | str = "cpu") -> TorchSoles:
        """From a ``SoleModel`` (held fixed: no gradient reaches the sole geometry)."""
        from remos_sim.physics.ground import ground_capsules

        rest = np.asarray(soles.toe_rest, dtype=np.float64)
        n = np.linalg.norm(rest, axis=-1, keepdims=True)
        f0 = np.where(n > 1e-9, rest / np.maximum(n, 1e-12), 0.0)
        t = lambda v, dt: torch.as_tensor(np.asarray(v), dtype=dt, device=device)  # noqa: E731
        return cls(ankles=t(soles.ankles, torch.int64), toes=t(soles.toes, torch.int64), f0=t(f0, torch.float64),
                   corners=t(soles.corners, torch.float64), ground=t(ground_capsules(skeleton), torch.bool))


def _flat_frame(f: torch.Tensor) -> torch.Tensor:
    """(..., 3, 3) columns (f, lateral, up') of unit foot directions f (..., 3), the lateral axis
    horizontal: ``F(f) = [f, norm(z x f), f x norm(z x f)]`` (as ``physics.ground._flat_frame``)."""
    z = torch.zeros_like(f)
    z[..., 2] = 1.0
    lat = torch.linalg.cross(z, f, dim=-1)
    n2 = (lat * lat).sum(-1, keepdim=True)
    vertical = n2 <= 1e-18
    x_axis = torch.zeros_like(f)
    x_axis[..., 0] = 1.0
    lat = torch.where(vertical, x_axis, lat / torch.sqrt(torch.where(vertical, torch.ones_like(n2), n2)))
    up = torch.linalg.cross(f, lat, dim=-1)
    return torch.stack([f, lat, up], dim=-1)


def sole_corners(x: torch.Tensor, soles: TorchSoles) -> torch.Tensor:
    """(..., 2, 8, 3) world sole corners [m] posed on joint positions x (..., J, 3) [m].

    ``corner = ankle + F(f) F(f0)^T c`` with f the unit ankle->toe direction (no roll about the foot),
    f0 and c the fixed sole model; identity rotation where the skeleton has no toe bone. Equals
    :func:`remos_sim.physics.ground.sole_corners_w` (tested to 1e-12 m) and is differentiable in x.
    """
    x = x.to(torch.float64)
    ankle = x[..., soles.ankles, :]  # (..., 2, 3)
    d = x[..., soles.toes, :] - ankle
    has_toe = (soles.f0 * soles.f0).sum(-1) > 0.5  # (2,)
    n2 = (d * d).sum(-1, keepdim=True)
    ok = (n2 > 1e-18) & has_toe[:, None]
    f0 = torch.where(has_toe[:, None], soles.f0, torch.tensor([1.0, 0.0, 0.0], dtype=torch.float64,
                                                              device=x.device))
    f = torch.where(ok, d / torch.sqrt(torch.where(ok, n2, torch.ones_like(n2))), f0.expand_as(d))
    R = _flat_frame(f) @ _flat_frame(f0).transpose(-1, -2)  # (..., 2, 3, 3)
    return ankle[..., None, :] + torch.einsum("...sij,skj->...ski", R, soles.corners)


def ground_geometry(
    e0: torch.Tensor, e1: torch.Tensor, radius: torch.Tensor, x: torch.Tensor, soles: TorchSoles
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """The geometry that collides with the ground, as capsules for :func:`ground_terms`.

    The ground-colliding body capsules plus the 16 sole corners as capsules of zero length and radius.
    Args:
      e0, e1: (..., C, 3) capsule end points [m]; radius: (C,); x: (..., J, 3) joints [m].
    Returns:
      g0, g1: (..., C_g + 16, 3), g_radius: (C_g + 16,).
    """
    corners = sole_corners(x, soles).flatten(-3, -2)  # (..., 16, 3)
    sel = soles.ground
    g0 = torch.cat([e0[..., sel, :].to(torch.float64), corners], dim=-2)
    g1 = torch.cat([e1[..., sel, :].to(torch.float64), corners], dim=-2)
    return g0, g1, torch.cat([radius[sel].to(torch.float64), radius.new_zeros(corners.shape[-2],
                                                                               dtype=torch.float64)])


def foot_points(x: torch.Tensor, soles: TorchSoles) -> torch.Tensor:
    """(..., 2, 3) per foot: x, y the mean of ankle and toe (the point ``plausibility.foot_skating_mm``
    follows), z the sole's lowest corner (which decides ground contact; no gradient) [m]."""
    x = x.to(torch.float64)
    xy = 0.5 * (x[..., soles.ankles, :2] + x[..., soles.toes, :2])
    with torch.no_grad():
        z = sole_corners(x, soles)[..., 2].amin(-1)  # (..., 2)
    return torch.cat([xy, z[..., None]], dim=-1)


def run_means(x: torch.Tensor, down: torch.Tensor) -> torch.Tensor:
    """(..., N, P, D) for each point, the mean of `x` (..., N, P, D) over the run of consecutive frames
    in which `down` (..., N, P) holds that contains frame n (`x` itself where it does not hold).

    The target of foot locking: a foot on the ground should stay at one place for the whole contact.
    """
    N = x.shape[-3]
    m = down.to(x.dtype)
    idx = torch.arange(N, device=x.device).view(-1, 1).expand(down.shape)  # (..., N, P)
    prev = torch.cat([torch.zeros_like(down[..., :1, :]), down[..., :-1, :]], dim=-2)
    nxt = torch.cat([down[..., 1:, :], torch.zeros_like(down[..., :1, :])], dim=-2)
    first = torch.where(down & ~prev, idx, torch.full_like(idx, -1)).cummax(dim=-2).values  # run start at or before n
    last = torch.where(down & ~nxt, idx, torch.full_like(idx, N)).flip(-2).cummin(dim=-2).values.flip(-2)
    cs = torch.cat([torch.zeros_like(x[..., :1, :, :]), (x * m[..., None]).cumsum(-3)], dim=-3)  # (..., N+1, P, D)
    cn = torch.cat([torch.zeros_like(m[..., :1, :]), m.cumsum(-2)], dim=-2)  # (..., N+1, P)
    hi, lo = (last.clamp(max=N - 1) + 1), first.clamp(min=0)

    def sums(i):  # (..., N, P, D) and (..., N, P): the cumulative sums at frame i[..., n, p]
        return torch.gather(cs, -3, i[..., None].expand(*i.shape, x.shape[-1])), torch.gather(cn, -2, i)

    (s_hi, n_hi), (s_lo, n_lo) = sums(hi), sums(lo)
    mean = (s_hi - s_lo) / (n_hi - n_lo).clamp(min=1.0)[..., None]
    return torch.where(down[..., None], mean, x)
