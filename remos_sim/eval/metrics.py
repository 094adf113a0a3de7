"""Pose metrics of Sec. 5.3 and the embedding statistics (FID, Diversity, Multimodality).

MPJPE and MPJVE are computed on the reactor's absolute joint positions. The world frame and the
normalized frame of Sec. 5.1 differ by the actor's root translation, which generated and real
reactors share, so both frames give the same numbers.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable

import numpy as np
import scipy.linalg


def mpjpe(pred_w: np.ndarray, target_w: np.ndarray) -> float:
    """Mean per-joint position error [mm] of (..., N, J, 3) joint positions in metres."""
    return float(np.linalg.norm(np.asarray(pred_w, np.float64) - target_w, axis=-1).mean() * 1000.0)


def mpjve(pred_w: np.ndarray, target_w: np.ndarray) -> float:
    """Mean per-frame, per-joint velocity error [mm per frame] of (..., N, J, 3) positions in metres.

    The velocity of frame n is the displacement from frame n to n+1 (N-1 values per clip).
    """
    dp = np.diff(np.asarray(pred_w, np.float64), axis=-3)
    dt = np.diff(np.asarray(target_w, np.float64), axis=-3)
    return float(np.linalg.norm(dp - dt, axis=-1).mean() * 1000.0)


def gaussian_stats(emb: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Mean (D,) and covariance (D, D) of (M, D) embeddings, in float64."""
    e = np.asarray(emb, dtype=np.float64)
    if e.ndim != 2 or e.shape[0] < 2:
        raise ValueError(f"embeddings must be (M >= 2, D), got {e.shape}")
    return e.mean(0), np.cov(e, rowvar=False)


def frechet_distance(mu1: np.ndarray, cov1: np.ndarray, mu2: np.ndarray, cov2: np.ndarray) -> float:
    """||mu1 - mu2||^2 + tr(C1 + C2 - 2 (C1 C2)^(1/2)), the Frechet distance of two Gaussians."""
    diff = mu1 - mu2
    with warnings.catch_warnings():  # few samples give singular covariances; handled below
        warnings.simplefilter("ignore")
        covmean = scipy.linalg.sqrtm(cov1 @ cov2)
    if not np.isfinite(covmean).all():  # singular product: regularize, as the usual FID code does
        eps = 1e-6 * np.eye(cov1.shape[0])
        covmean = scipy.linalg.sqrtm((cov1 + eps) @ (cov2 + eps))
    covmean = np.real(covmean)
    return float(diff @ diff + np.trace(cov1) + np.trace(cov2) - 2.0 * np.trace(covmean))


def fid(emb_gen: np.ndarray, emb_real: np.ndarray) -> float:
    """FID between generated and real (M, D) embeddings."""
    return frechet_distance(*gaussian_stats(emb_gen), *gaussian_stats(emb_real))


def diversity(emb: np.ndarray, *, pairs: int = 300, seed: int = 0) -> float:
    """Mean distance between `pairs` random pairs of distinct (M, D) embeddings (the usual Diversity)."""
    e = np.asarray(emb, dtype=np.float64)
    m = e.shape[0]
    if m < 2:
        return float("nan")
    rng = np.random.default_rng(seed)
    i = rng.integers(0, m, size=pairs)
    j = (i + rng.integers(1, m, size=pairs)) % m  # j != i
    return float(np.linalg.norm(e[i] - e[j], axis=-1).mean())


def multimodality(emb: np.ndarray) -> tuple[float, float]:
    """Multimodality of (A, S, D) embeddings: S samples for each of A actors.

    Per actor, the mean distance over all pairs of its S samples; returns the mean over actors and
    the half-width of its 95 % confidence interval (1.96 standard errors).
    """
    e = np.asarray(emb, dtype=np.float64)
    if e.ndim != 3 or e.shape[1] < 2:
        raise ValueError(f"multimodality needs (A, S >= 2, D) embeddings, got {e.shape}")
    iu = np.triu_indices(e.shape[1], k=1)
    d = np.linalg.norm(e[:, :, None] - e[:, None, :], axis=-1)[:, iu[0], iu[1]].mean(-1)  # (A,)
    half = 1.96 * d.std(ddof=1) / np.sqrt(len(d)) if len(d) > 1 else float("nan")
    return float(d.mean()), float(half)


def bootstrap_mean(x, *, resamples: int = 2000, seed: int = 0) -> tuple[float, float, float]:
    """(mean, low, high) of the finite values of x (one value per clip): the mean and the 95 % percentile
    interval of the mean over `resamples` bootstrap resamples of the values; NaN where there are none."""
    v = np.asarray(x, np.float64).ravel()
    v = v[np.isfinite(v)]
    if len(v) == 0:
        return float("nan"), float("nan"), float("nan")
    means = v[np.random.default_rng(seed).integers(0, len(v), (resamples, len(v)))].mean(1)
    return float(v.mean()), float(np.percentile(means, 2.5)), float(np.percentile(means, 97.5))


def bootstrap_interval(statistic: Callable[[np.ndarray], float], n: int, *, resamples: int = 200,
                       seed: int = 0) -> tuple[float, float]:
    """The 95 % percentile interval of a statistic of n items (clips) under bootstrap resampling of the
    items: `statistic(idx)` computes it on the items (M,) idx, drawn with replacement. For statistics that
    are not a mean of per-item values (FID). NaN for n < 2."""
    if n < 2:
        return float("nan"), float("nan")
    rng = np.random.default_rng(seed)
    vals = np.asarray([statistic(rng.integers(0, n, n)) for _ in range(resamples)], np.float64)
    vals = vals[np.isfinite(vals)]
    if len(vals) == 0:
        return float("nan"), float("nan")
    return float(np.percentile(vals, 2.5)), float(np.percentile(vals, 97.5))
