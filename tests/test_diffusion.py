"""Diffusion math: schedule constants, posterior, DDPM/DDIM samplers, the guidance hook, editing."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from remos_sim.diffusion import (
    GradientGuidance,
    Known,
    NoiseSchedule,
    SamplerConfig,
    frame_mask,
    joint_mask,
    regress,
    sample,
    timesteps,
)


@pytest.fixture(scope="module")
def sched() -> NoiseSchedule:
    return NoiseSchedule(T=500, beta_start=1e-4, beta_end=0.02)


def test_schedule_constants_match_float64_formulas(sched):
    T = 500
    betas = [1e-4 + (0.02 - 1e-4) * i / (T - 1) for i in range(T)]
    abar = []
    p = 1.0
    for b in betas:
        p *= 1.0 - b
        abar.append(p)
    np.testing.assert_allclose(sched.betas_64, betas, rtol=1e-13, atol=0)
    np.testing.assert_allclose(sched.alphas_cumprod_64, abar, rtol=1e-12, atol=0)
    # the float32 tensors are the float64 values cast once (relative error of float32 rounding)
    np.testing.assert_allclose(sched.alphas_cumprod.numpy(), abar, rtol=6e-8, atol=0)
    np.testing.assert_allclose(sched.sqrt_one_minus_alphas_cumprod.numpy(), np.sqrt(1 - np.asarray(abar)), rtol=6e-8)
    assert sched.alphas_cumprod.dtype == torch.float32
    assert abar[-1] == pytest.approx(math.exp(sum(math.log(1 - b) for b in betas)), rel=1e-12)
    assert 0.005 < abar[-1] < 0.008  # T = 500 linear betas leave ~0.66 % of the signal variance


def test_zero_terminal_snr_schedule():
    """Lin et al.'s rescaling: sqrt(abar) is the plain one mapped affinely so that its first value stays and
    the last becomes exactly 0 (float64, 1e-12); the first sampling step then sees pure noise."""
    plain = NoiseSchedule(T=500)
    z = NoiseSchedule(T=500, zero_snr=True)
    sq = np.sqrt(plain.alphas_cumprod_64)
    want = (sq - sq[-1]) * sq[0] / (sq[0] - sq[-1])
    np.testing.assert_allclose(np.sqrt(z.alphas_cumprod_64), want, rtol=0, atol=1e-12)
    assert z.alphas_cumprod_64[-1] == 0.0 and z.betas_64[-1] == pytest.approx(1.0, abs=1e-12)
    assert np.all(np.diff(z.alphas_cumprod_64) < 0) and np.all((z.betas_64 > 0) & (z.betas_64 <= 1.0))
    g = torch.Generator().manual_seed(0)
    z0, eps = torch.randn(2, 5, 3, generator=g), torch.randn(2, 5, 3, generator=g)
    assert torch.equal(z.q_sample(z0, torch.tensor([499, 499]), eps), eps)
    assert NoiseSchedule.from_config(type("C", (), {"T": 500, "beta_start": 1e-4, "beta_end": 0.02,
                                                    "zero_snr": True})()).zero_snr
    # both samplers run through the terminal step (beta = 1) to finite output
    for cfg in (SamplerConfig(kind="ddim", steps=10), SamplerConfig(kind="ddpm")):
        out = sample(lambda zt, t: 0.5 * zt, (2, 4, 3), z, cfg, generator=torch.Generator().manual_seed(1))
        assert torch.isfinite(out).all()


def test_q_sample_is_eq1(sched):
    g = torch.Generator().manual_seed(0)
    z0 = torch.randn(4, 3, 2, generator=g, dtype=torch.float64)
    eps = torch.randn(4, 3, 2, generator=g, dtype=torch.float64)
    t = torch.tensor([0, 1, 250, 499])
    ab = torch.as_tensor(sched.alphas_cumprod_64[t.numpy()])[:, None, None]
    ref = ab.sqrt() * z0 + (1 - ab).sqrt() * eps
    torch.testing.assert_close(sched.q_sample(z0.float(), t, eps.float()).double(), ref, atol=1e-6, rtol=1e-6)


def test_posterior_matches_gaussian_conditioning(sched):
    """q(x_{t-1} | x_t, x_0) from Bayes' rule on x_{t-1} ~ N(sqrt(abar_{t-1}) x0, 1 - abar_{t-1}) and
    x_t | x_{t-1} ~ N(sqrt(alpha_t) x_{t-1}, beta_t), in float64, against the schedule's coefficients."""
    x0, xt = 0.7, -0.3
    for t in (1, 2, 50, 250, 499):
        ab_prev = sched.alphas_cumprod_64[t - 1]
        a, b = 1 - sched.betas_64[t], sched.betas_64[t]
        precision = 1 / (1 - ab_prev) + a / b
        mean = (math.sqrt(ab_prev) * x0 / (1 - ab_prev) + math.sqrt(a) * xt / b) / precision
        var = 1 / precision
        got_mean = sched.posterior_mean_coef1_64[t] * x0 + sched.posterior_mean_coef2_64[t] * xt
        assert got_mean == pytest.approx(mean, rel=1e-10)
        assert sched.posterior_variance_64[t] == pytest.approx(var, rel=1e-10)
        m32, v32, lv32 = sched.posterior(torch.tensor([x0]), torch.tensor([xt]), torch.tensor([t]))
        assert float(m32) == pytest.approx(mean, rel=1e-5, abs=1e-7)
        assert float(v32) == pytest.approx(var, rel=1e-5)
        assert float(lv32) == pytest.approx(math.log(var), rel=1e-5)
    # t = 0: the posterior mean is x0 itself
    m0, v0, _ = sched.posterior(torch.tensor([x0]), torch.tensor([xt]), torch.tensor([0]))
    assert float(m0) == pytest.approx(x0, rel=1e-6) and float(v0) == 0.0


def test_timesteps():
    s = NoiseSchedule()
    assert timesteps(s, SamplerConfig(kind="ddpm")) == list(range(499, -1, -1))
    ts = timesteps(s, SamplerConfig(kind="ddim", steps=25))
    assert len(ts) == 25 and ts[0] == 499 and ts[-1] == 0 and all(a > b for a, b in zip(ts, ts[1:], strict=False))
    with pytest.raises(ValueError):
        SamplerConfig(kind="euler")


def gaussian_denoiser(sched: NoiseSchedule, mu: float, s: float):
    """The exact E[x0 | x_t] for data x0 ~ N(mu, s^2) elementwise (the ideal x0 predictor)."""
    ab = torch.as_tensor(sched.alphas_cumprod_64)

    def f(z, t):
        a = ab[t].to(z.dtype).reshape(-1, *([1] * (z.dim() - 1)))
        gain = a.sqrt() * s**2 / (a * s**2 + 1 - a)
        return mu + gain * (z - a.sqrt() * mu)

    return f


@pytest.mark.parametrize("cfg", [SamplerConfig(kind="ddpm"), SamplerConfig(kind="ddim", steps=500, eta=1.0)])
def test_ancestral_samplers_reproduce_the_data_distribution(sched, cfg):
    """With the exact x0 predictor of N(mu, s^2) data, DDPM (and DDIM with eta = 1 over all steps) draw N(mu, s^2)."""
    mu, s = 0.5, 0.2
    g = torch.Generator().manual_seed(0)
    x = sample(gaussian_denoiser(sched, mu, s), (4000, 1), sched, cfg, generator=g)
    # 4000 draws: standard errors of the mean and std are ~0.0032 and ~0.0022
    assert float(x.mean()) == pytest.approx(mu, abs=0.015)
    assert float(x.std()) == pytest.approx(s, abs=0.012)


def test_deterministic_ddim_follows_the_probability_flow(sched):
    """DDIM with eta = 0 over all T steps is the probability-flow map x_T -> x0, which for Gaussian data
    is affine: x0 = mu + s (x_T - sqrt(abar_T) mu) / sigma_T, with sigma_T^2 = abar_T s^2 + 1 - abar_T
    (the N(0, I) start is not exactly the T = 500 marginal, hence the small shift of the mean)."""
    mu, s = 0.5, 0.2
    ab = sched.abar(sched.T - 1)
    sig = math.sqrt(ab * s**2 + 1 - ab)
    g = torch.Generator().manual_seed(0)
    x_T = torch.randn(2000, 1, generator=torch.Generator().manual_seed(0))
    x = sample(gaussian_denoiser(sched, mu, s), (2000, 1), sched, SamplerConfig(kind="ddim", steps=500),
               generator=g)
    ref = mu + s * (x_T - math.sqrt(ab) * mu) / sig  # the same start noise (first draw of the generator)
    torch.testing.assert_close(x, ref, atol=0.01, rtol=0)
    # the fast sampler (25 steps) keeps the mean; its spread shrinks (first-order steps), here by < 20 %
    x25 = sample(gaussian_denoiser(sched, mu, s), (2000, 1), sched, SamplerConfig(kind="ddim", steps=25),
                 generator=torch.Generator().manual_seed(0))
    assert float(x25.mean()) == pytest.approx(float(ref.mean()), abs=0.01)
    assert 0.8 * s < float(x25.std()) < s


def test_seed_makes_sampling_reproducible(sched):
    f = gaussian_denoiser(sched, 0.0, 1.0)
    run = lambda seed, cfg: sample(f, (3, 4), sched, cfg, generator=torch.Generator().manual_seed(seed))  # noqa: E731
    for cfg in (SamplerConfig(kind="ddpm"), SamplerConfig(kind="ddim", steps=10, eta=0.5)):
        assert torch.equal(run(1, cfg), run(1, cfg))
        assert not torch.equal(run(1, cfg), run(2, cfg))


def test_guidance_hook_is_eq11_and_lowers_g():
    target = torch.tensor([1.0, -2.0, 0.5])
    G = lambda z, t: ((z - target) ** 2).sum()  # noqa: E731
    hook = GradientGuidance(gamma=0.1, objective=G)
    z0 = torch.zeros(1, 3)
    t = torch.zeros(1, dtype=torch.long)
    out = hook(z0, t)
    torch.testing.assert_close(out, z0 - 0.1 * 2 * (z0 - target))  # Eq. 11 with grad G = 2 (z - target)
    assert G(out, t) < G(z0, t)
    by_grad = GradientGuidance(gamma=0.1, gradient=lambda z, t: 2 * (z - target))
    torch.testing.assert_close(by_grad(z0, t), out)
    with pytest.raises(ValueError):
        GradientGuidance(gamma=1.0)


def test_guidance_lowers_g_of_samples(sched):
    f = gaussian_denoiser(sched, 0.0, 1.0)
    G = lambda z, t: ((z - 2.0) ** 2).sum()  # noqa: E731
    t0 = torch.zeros(1, dtype=torch.long)
    for cfg in (SamplerConfig(kind="ddpm"), SamplerConfig(kind="ddim", steps=20)):
        plain = sample(f, (64, 3), sched, cfg, generator=torch.Generator().manual_seed(0))
        guided = sample(f, (64, 3), sched, cfg, generator=torch.Generator().manual_seed(0),
                        hooks=[GradientGuidance(gamma=0.05, objective=G)])
        assert G(guided, t0) < 0.5 * G(plain, t0)


def test_editing_returns_known_values_exactly(sched):
    N, J = 8, 5
    g = torch.Generator().manual_seed(3)
    values = torch.randn(2, N, J, 3, generator=g)
    mask = (joint_mask(N, J, [1, 3]) | frame_mask(N, J, [0, 7]))[None].expand(2, N, J, 1)
    known = Known(values, mask)
    f = gaussian_denoiser(sched, 0.0, 1.0)
    for cfg in (SamplerConfig(kind="ddpm"), SamplerConfig(kind="ddim", steps=10)):
        out = sample(f, (2, N, J, 3), sched, cfg, generator=torch.Generator().manual_seed(0), known=known)
        m = mask.expand_as(values)
        assert torch.equal(out[m], values[m])
        assert not torch.equal(out[~m], values[~m])
    out = regress(f, (2, N, J, 3), known=known)
    assert torch.equal(out[mask.expand_as(values)], values[mask.expand_as(values)])


def test_known_inputs_are_forward_diffused_with_fixed_noise(sched):
    values = torch.ones(1, 4, 2, 3)
    mask = torch.zeros(1, 4, 2, 1, dtype=torch.bool)
    mask[:, 1] = True
    known = Known(values, mask)
    eps = torch.randn(1, 4, 2, 3, generator=torch.Generator().manual_seed(0))
    z = torch.zeros(1, 4, 2, 3)
    t = torch.tensor([300])
    got = known.apply_input(z, t, sched, eps)
    torch.testing.assert_close(got[:, 1], sched.q_sample(values, t, eps)[:, 1])
    assert torch.equal(got[:, 0], z[:, 0])
    seen = []

    def f(zt, tt):
        seen.append((int(tt[0]), zt[:, 1].clone()))
        return torch.zeros_like(zt)

    sample(f, (1, 4, 2, 3), sched, SamplerConfig(kind="ddim", steps=5), generator=torch.Generator().manual_seed(0),
           known=known)
    # the known entries seen by the network all share one noise draw: (z_t - sqrt(ab) x0) / sqrt(1 - ab)
    eps_seen = [(zt - sched.abar(t) ** 0.5 * values[:, 1]) / (1 - sched.abar(t)) ** 0.5 for t, zt in seen]
    for e in eps_seen[1:]:
        torch.testing.assert_close(e, eps_seen[0], atol=1e-4, rtol=1e-4)
