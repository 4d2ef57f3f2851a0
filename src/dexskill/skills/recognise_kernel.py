"""The recogniser's per-sample forward step in numba (the maths: :mod:`dexskill.skills.recognise`).

One sample costs skills × knots × features for the emissions and skills × hypotheses ×
knots for the chains; numpy spends most of a sample's time between those few operations,
which is why the loop is written out here.
"""

from __future__ import annotations

import numba
import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]


@numba.njit(cache=True, nogil=True)
def forward_step(
    x: FloatArray,
    start: FloatArray,
    inv_sigma: FloatArray,
    shape: FloatArray,
    shape_norm: FloatArray,
    log_norm: FloatArray,
    amplitudes: FloatArray,
    n_speeds: int,
    one: FloatArray,
    two: FloatArray,
    quad_cap: float,
    alpha: FloatArray,
    increment: FloatArray,
) -> None:
    """Advance every chain by one sample, in place.

    Args:
        x: the sample's features (d,).
        start: each motion's first knot (k, 1, d).
        inv_sigma: the knots' inverse spreads (k, n, d).
        shape: the knots' departure from the start, in spreads (k, n, d).
        shape_norm: its squared norm (k, n).
        log_norm: the Gaussians' normalisers (k, n).
        amplitudes: the amplitude hypotheses (a,).
        n_speeds: speed hypotheses per amplitude; hypothesis h = amplitude h // n_speeds.
        one: the chance of a one-knot advance (k, a · n_speeds).
        two: the chance of a two-knot advance (k, a · n_speeds).
        quad_cap: the cap on a sample's squared normalised error.
        alpha: the chains' filtered phase distributions (k, a · n_speeds, n), updated.
        increment: each chain's log predictive likelihood of the sample (k, a · n_speeds), written.
    """
    k_skills, n_knots, n_features = inv_sigma.shape
    n_amp = amplitudes.shape[0]
    log_b = np.empty((n_amp, n_knots))
    pred = np.empty(n_knots)
    for k in range(k_skills):
        top = -np.inf
        for n in range(n_knots):
            big_a = 0.0
            big_b = 0.0
            for d in range(n_features):
                w = (x[d] - start[k, 0, d]) * inv_sigma[k, n, d]
                big_a += w * w
                big_b += w * shape[k, n, d]
            for a in range(n_amp):
                amp = amplitudes[a]
                q = big_a - 2.0 * amp * big_b + amp * amp * shape_norm[k, n]
                if q > quad_cap:
                    q = quad_cap
                v = log_norm[k, n] - 0.5 * q
                log_b[a, n] = v
                if v > top:
                    top = v
        for a in range(n_amp):
            for n in range(n_knots):
                log_b[a, n] = np.exp(log_b[a, n] - top)
        for h in range(n_amp * n_speeds):
            a = h // n_speeds
            p1 = one[k, h]
            p2 = two[k, h]
            stay = 1.0 - p1 - p2
            for n in range(n_knots):
                v = stay * alpha[k, h, n]
                if n >= 1:
                    v += p1 * alpha[k, h, n - 1]
                if n >= 2:
                    v += p2 * alpha[k, h, n - 2]
                pred[n] = v
            last = n_knots - 1
            pred[last] += p1 * alpha[k, h, last] + p2 * (alpha[k, h, last - 1] + alpha[k, h, last])
            c = 0.0
            for n in range(n_knots):
                pred[n] *= log_b[a, n]
                c += pred[n]
            if c <= 0.0:
                c = 1e-300
            for n in range(n_knots):
                alpha[k, h, n] = pred[n] / c
            increment[k, h] = top + np.log(c)
