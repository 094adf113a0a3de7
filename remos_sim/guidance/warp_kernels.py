"""The contact terms of :mod:`remos_sim.guidance.capsule_terms` as Warp kernels, as torch autograd functions.

Same functions, same signatures, same values (float64 throughout; the tests hold them to the torch
reference at 1e-9 m and their gradients to finite differences). Each function launches

  1. a kernel outside the tape for the discrete choices (closest-point parameters of each segment
     pair, the lowest capsule of each frame): these carry no gradient (envelope theorem, see
     :mod:`capsule_terms`);
  2. a differentiable kernel under a ``wp.Tape`` that is smooth given those choices; torch's
     backward replays the tape with the incoming gradient and hands the end-point gradients back.

The sole geometry of the ground terms (:func:`capsule_terms.ground_geometry`) is posed in torch and fed
to these kernels as zero-radius capsules, so autograd chains through it. Foot locking (the skating term,
:func:`capsule_terms.run_means`) is a plain quadratic pull in torch and has no kernel.

Kernels run on the device of the input tensors (``cpu`` or ``cuda:N``). Warp compiles the module
once per machine and caches it (``~/.cache/warp``); the first call in a fresh cache takes seconds.
"""

from __future__ import annotations

import contextlib
import functools
import math
from collections.abc import Callable, Sequence

import torch
import warp as wp

from remos_sim.guidance.capsule_terms import EPS_DIST2, EPS_LEN2, EPS_PARALLEL

_EPS_DIST2 = wp.constant(wp.float64(EPS_DIST2))
_EPS_LEN2 = wp.constant(wp.float64(EPS_LEN2))
_EPS_PARALLEL = wp.constant(wp.float64(EPS_PARALLEL))


@functools.cache
def _init() -> None:
    wp.config.log_level = wp.LOG_WARNING  # no banner, no per-module load lines
    wp.init()


# Kernels ------------------------------------------------------------------------------------------


@wp.func
def _clamp01(x: wp.float64) -> wp.float64:
    return wp.min(wp.max(x, wp.float64(0.0)), wp.float64(1.0))


@wp.func
def _closest_params(p0: wp.vec3d, p1: wp.vec3d, q0: wp.vec3d, q1: wp.vec3d) -> wp.vec2d:
    """(s, t) of the closest points of two segments (Ericson 5.1.9), as in capsule_terms."""
    d1 = p1 - p0
    d2 = q1 - q0
    r = p0 - q0
    a = wp.dot(d1, d1)
    e = wp.dot(d2, d2)
    f = wp.dot(d2, r)
    s = wp.float64(0.0)
    t = wp.float64(0.0)
    if a <= _EPS_LEN2:
        if e > _EPS_LEN2:
            t = _clamp01(f / e)
    else:
        c = wp.dot(d1, r)
        if e <= _EPS_LEN2:
            s = _clamp01(-c / a)
        else:
            b = wp.dot(d1, d2)
            denom = a * e - b * b
            if denom > _EPS_PARALLEL * a * e:
                s = _clamp01((b * f - c * e) / denom)
            t = (b * s + f) / e
            if t < wp.float64(0.0):
                t = wp.float64(0.0)
                s = _clamp01(-c / a)
            elif t > wp.float64(1.0):
                t = wp.float64(1.0)
                s = _clamp01((b - c) / a)
    return wp.vec2d(s, t)


@wp.func
def _distance(
    p0: wp.vec3d, p1: wp.vec3d, q0: wp.vec3d, q1: wp.vec3d, s: wp.float64, t: wp.float64
) -> wp.float64:
    d = (p0 + s * (p1 - p0)) - (q0 + t * (q1 - q0))
    return wp.sqrt(wp.dot(d, d) + _EPS_DIST2)


@wp.kernel
def _pair_params_kernel(
    ea0: wp.array2d(dtype=wp.vec3d),
    ea1: wp.array2d(dtype=wp.vec3d),
    eb0: wp.array2d(dtype=wp.vec3d),
    eb1: wp.array2d(dtype=wp.vec3d),
    st: wp.array3d(dtype=wp.vec2d),
):
    f, i, j = wp.tid()
    st[f, i, j] = _closest_params(ea0[f, i], ea1[f, i], eb0[f, j], eb1[f, j])


@wp.kernel
def _pair_sd_kernel(
    ea0: wp.array2d(dtype=wp.vec3d),
    ea1: wp.array2d(dtype=wp.vec3d),
    ra: wp.array(dtype=wp.float64),
    eb0: wp.array2d(dtype=wp.vec3d),
    eb1: wp.array2d(dtype=wp.vec3d),
    rb: wp.array(dtype=wp.float64),
    st: wp.array3d(dtype=wp.vec2d),
    sd: wp.array3d(dtype=wp.float64),
):
    f, i, j = wp.tid()
    p = st[f, i, j]
    sd[f, i, j] = _distance(ea0[f, i], ea1[f, i], eb0[f, j], eb1[f, j], p[0], p[1]) - ra[i] - rb[j]


@wp.kernel
def _penetration_kernel(
    ea0: wp.array2d(dtype=wp.vec3d),
    ea1: wp.array2d(dtype=wp.vec3d),
    ra: wp.array(dtype=wp.float64),
    eb0: wp.array2d(dtype=wp.vec3d),
    eb1: wp.array2d(dtype=wp.vec3d),
    rb: wp.array(dtype=wp.float64),
    st: wp.array3d(dtype=wp.vec2d),
    weights: wp.array3d(dtype=wp.float64),
    power: wp.float64,
    out: wp.array(dtype=wp.float64),
):
    f, i, j = wp.tid()
    p = st[f, i, j]
    depth = ra[i] + rb[j] - _distance(ea0[f, i], ea1[f, i], eb0[f, j], eb1[f, j], p[0], p[1])
    if depth > wp.float64(0.0):
        wp.atomic_add(out, f, weights[f, i, j] * wp.pow(depth, power))


@wp.kernel
def _lowest_kernel(
    e0: wp.array2d(dtype=wp.vec3d),
    e1: wp.array2d(dtype=wp.vec3d),
    radius: wp.array(dtype=wp.float64),
    lowest: wp.array(dtype=wp.int32),
):
    f = wp.tid()
    best = wp.int32(0)
    best_z = wp.min(e0[f, 0][2], e1[f, 0][2]) - radius[0]
    for c in range(1, e0.shape[1]):
        z = wp.min(e0[f, c][2], e1[f, c][2]) - radius[c]
        if z < best_z:
            best_z = z
            best = wp.int32(c)
    lowest[f] = best


@wp.kernel
def _ground_kernel(
    e0: wp.array2d(dtype=wp.vec3d),
    e1: wp.array2d(dtype=wp.vec3d),
    radius: wp.array(dtype=wp.float64),
    lowest: wp.array(dtype=wp.int32),
    float_tol: wp.float64,
    power: wp.float64,
    pen: wp.array(dtype=wp.float64),
    flt: wp.array(dtype=wp.float64),
):
    f, c = wp.tid()
    bottom = wp.min(e0[f, c][2], e1[f, c][2]) - radius[c]
    if bottom < wp.float64(0.0):
        wp.atomic_add(pen, f, wp.pow(-bottom, power))
    if c == lowest[f]:
        above = bottom - float_tol
        if above > wp.float64(0.0):
            wp.atomic_add(flt, f, wp.pow(above, power))


# torch <-> warp -----------------------------------------------------------------------------------

_Launch = Callable[[Sequence[wp.array]], Sequence[wp.array]]


def _to_wp(x: torch.Tensor, vec: bool, grad: bool) -> wp.array:
    x = x.detach().to(torch.float64).contiguous()
    return wp.from_torch(x, dtype=wp.vec3d if vec else wp.float64, requires_grad=grad)


class _TapeFunction(torch.autograd.Function):
    """Runs `launch` on warp views of the inputs under a tape; backward replays the tape."""

    @staticmethod
    def forward(ctx, launch: _Launch, vec: tuple[bool, ...], *inputs: torch.Tensor):  # type: ignore[override]
        grads = tuple(bool(x.requires_grad) for x in inputs)
        ctx.device = inputs[0].device
        with _torch_stream(ctx.device):
            w_in = [_to_wp(x, v, g) for x, v, g in zip(inputs, vec, grads, strict=True)]
            tape = wp.Tape()
            with tape:
                w_out = list(launch(w_in))
            out = tuple(wp.to_torch(o).clone() for o in w_out)
        ctx.tape, ctx.w_in, ctx.w_out, ctx.grads = tape, w_in, w_out, grads
        ctx.dtypes = tuple(x.dtype for x in inputs)
        return out

    @staticmethod
    def backward(ctx, *grad_out: torch.Tensor):  # type: ignore[override]
        tape: wp.Tape = ctx.tape
        with _torch_stream(ctx.device):
            seeds = {}
            for o, g in zip(ctx.w_out, grad_out, strict=True):
                if g is not None:
                    seeds[o] = wp.from_torch(g.detach().to(torch.float64).contiguous(), dtype=o.dtype)
            tape.backward(grads=seeds)
            result = [
                wp.to_torch(w.grad).clone().to(dt) if g else None
                for w, g, dt in zip(ctx.w_in, ctx.grads, ctx.dtypes, strict=True)
            ]
            tape.zero()  # the graph may be walked again (retain_graph, gradcheck)
        return (None, None, *result)


def _torch_stream(device: torch.device):
    """On CUDA, launch on torch's current stream so torch and Warp work stay ordered."""
    if device.type != "cuda":
        return contextlib.nullcontext()
    return wp.ScopedStream(wp.stream_from_torch(device))


def _apply(launch: _Launch, vec: tuple[bool, ...], *inputs: torch.Tensor) -> tuple[torch.Tensor, ...]:
    _init()
    return _TapeFunction.apply(launch, vec, *inputs)


def _device(x: torch.Tensor) -> str:
    return "cpu" if x.device.type == "cpu" else f"cuda:{x.device.index or 0}"


def _flat_pair(ea0, ea1, eb0, eb1):
    """Broadcast the leading dims of both persons; flatten them to frames."""
    lead = torch.broadcast_shapes(ea0.shape[:-2], ea1.shape[:-2], eb0.shape[:-2], eb1.shape[:-2])
    Ca, Cb = ea0.shape[-2], eb0.shape[-2]
    F = math.prod(lead)
    flat = [x.expand(*lead, x.shape[-2], 3).reshape(F, x.shape[-2], 3) for x in (ea0, ea1, eb0, eb1)]
    return lead, F, Ca, Cb, flat


def _pair_params(w_ea0, w_ea1, w_eb0, w_eb1, F, Ca, Cb, device) -> wp.array:
    st = wp.zeros((F, Ca, Cb), dtype=wp.vec2d, device=device)
    # Outside the tape: the closest-point parameters carry no gradient.
    wp.launch(_pair_params_kernel, dim=(F, Ca, Cb), inputs=[w_ea0, w_ea1, w_eb0, w_eb1], outputs=[st],
              device=device, record_tape=False)
    return st


# Public functions (same signatures as capsule_terms) --------------------------------------------


def pair_signed_distance(ea0, ea1, ra, eb0, eb1, rb) -> torch.Tensor:
    """(..., Ca, Cb) surface distance [m] of every capsule pair; see capsule_terms.pair_signed_distance."""
    lead, F, Ca, Cb, flat = _flat_pair(ea0, ea1, eb0, eb1)
    device = _device(ea0)

    def launch(w):
        w_ea0, w_ea1, w_ra, w_eb0, w_eb1, w_rb = w
        st = _pair_params(w_ea0, w_ea1, w_eb0, w_eb1, F, Ca, Cb, device)
        sd = wp.zeros((F, Ca, Cb), dtype=wp.float64, device=device, requires_grad=True)
        wp.launch(_pair_sd_kernel, dim=(F, Ca, Cb), inputs=[w_ea0, w_ea1, w_ra, w_eb0, w_eb1, w_rb, st],
                  outputs=[sd], device=device)
        return [sd]

    (sd,) = _apply(launch, (True, True, False, True, True, False), flat[0], flat[1], ra, flat[2], flat[3], rb)
    return sd.reshape(*lead, Ca, Cb)


def penetration(ea0, ea1, ra, eb0, eb1, rb, weights=None, power: float = 1.0) -> torch.Tensor:
    """(...,) per-frame weighted penetration [m^power]; see capsule_terms.penetration."""
    lead, F, Ca, Cb, flat = _flat_pair(ea0, ea1, eb0, eb1)
    device = _device(ea0)
    if weights is None:
        weights = torch.ones((), dtype=torch.float64, device=ea0.device)
    w_full = weights.to(torch.float64).expand(*lead, Ca, Cb).reshape(F, Ca, Cb)

    def launch(w):
        w_ea0, w_ea1, w_ra, w_eb0, w_eb1, w_rb, w_w = w
        st = _pair_params(w_ea0, w_ea1, w_eb0, w_eb1, F, Ca, Cb, device)
        out = wp.zeros(F, dtype=wp.float64, device=device, requires_grad=True)
        wp.launch(_penetration_kernel, dim=(F, Ca, Cb),
                  inputs=[w_ea0, w_ea1, w_ra, w_eb0, w_eb1, w_rb, st, w_w, wp.float64(power)],
                  outputs=[out], device=device)
        return [out]

    (out,) = _apply(launch, (True, True, False, True, True, False, False),
                    flat[0], flat[1], ra, flat[2], flat[3], rb, w_full)
    return out.reshape(lead)


def ground_terms(
    e0, e1, radius, float_tol: float = 0.005, power: float = 1.0
) -> tuple[torch.Tensor, torch.Tensor]:
    """Per-frame ground penetration and floating [m]; see capsule_terms.ground_terms."""
    lead = torch.broadcast_shapes(e0.shape[:-2], e1.shape[:-2])
    C = e0.shape[-2]
    F = math.prod(lead)
    x0, x1 = (x.expand(*lead, C, 3).reshape(F, C, 3) for x in (e0, e1))
    device = _device(e0)

    def launch(w):
        w_e0, w_e1, w_r = w
        lowest = wp.zeros(F, dtype=wp.int32, device=device)
        wp.launch(_lowest_kernel, dim=F, inputs=[w_e0, w_e1, w_r], outputs=[lowest], device=device,
                  record_tape=False)
        pen = wp.zeros(F, dtype=wp.float64, device=device, requires_grad=True)
        flt = wp.zeros(F, dtype=wp.float64, device=device, requires_grad=True)
        wp.launch(_ground_kernel, dim=(F, C),
                  inputs=[w_e0, w_e1, w_r, lowest, wp.float64(float_tol), wp.float64(power)],
                  outputs=[pen, flt], device=device)
        return [pen, flt]

    pen, flt = _apply(launch, (True, True, False), x0, x1, radius)
    return pen.reshape(lead), flt.reshape(lead)
