"""Signal helpers of extraction: time bases, runs of a boolean mask, Savitzky–Golay fits.

Resampling between a recording's rate and a skill's grid (:func:`interp_rows`,
:func:`sample_rows`, …); runs of a mask, with hysteresis, debouncing and their
refinement (:func:`hysteresis`, :func:`refine_runs`, …); smoothed derivatives and the
noise they carry (:func:`derivative`, :func:`speed_noise`); transitions of several tracks
merged into one (:func:`merge_close_transitions`).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from scipy.signal import savgol_coeffs, savgol_filter

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]


def interp_rows(t_raw: FloatArray, values: FloatArray, t: FloatArray) -> FloatArray:
    """Linear interpolation of (n, d) rows onto ``t``.

    Args:
        t_raw: the samples' times [s] (n,), increasing.
        values: the samples (n, d).
        t: the times wanted [s] (m,).

    Returns:
        The rows at ``t`` (m, d).
    """
    return np.stack([np.interp(t, t_raw, values[:, d]) for d in range(values.shape[1])], axis=1)


def nearest_index(t_raw: FloatArray, t: FloatArray) -> NDArray[np.intp]:
    """For each time of ``t``, the index of the nearest sample of ``t_raw`` (the later on a tie).

    Args:
        t_raw: the samples' times [s] (n,), increasing, n >= 2.
        t: the times [s] (m,).

    Returns:
        The indices (m,).
    """
    after = np.clip(np.searchsorted(t_raw, t), 1, len(t_raw) - 1)
    before = after - 1
    return np.where(t - t_raw[before] < t_raw[after] - t, before, after)


def sample_rows(
    t_raw: FloatArray, values: FloatArray, t: FloatArray, nearest: NDArray[np.intp]
) -> FloatArray:
    """(n_raw, ...) values at ``t``: linear between two finite neighbours, else the nearest sample's.

    Args:
        t_raw: the samples' times [s] (n,), n >= 2.
        values: the samples (n, ...), NaN where missing.
        t: the times wanted [s] (m,).
        nearest: ``nearest_index(t_raw, t)``.

    Returns:
        The values at ``t`` (m, ...).
    """
    after = np.clip(np.searchsorted(t_raw, t), 1, len(t_raw) - 1)
    before = after - 1
    w = ((t - t_raw[before]) / (t_raw[after] - t_raw[before])).reshape(-1, *([1] * (values.ndim - 1)))
    blended = (1 - w) * values[before] + w * values[after]
    return np.where(np.isfinite(blended), blended, values[nearest])


def fill_nearest(values: FloatArray, active: BoolArray) -> FloatArray:
    """(n, k, 3) values: NaN where not ``active``; where active but NaN, the track's nearest finite row.

    Args:
        values: per-track rows (n, k, 3).
        active: where each track is wanted (n, k).

    Returns:
        The filled copy (n, k, 3).
    """
    out = np.where(active[..., None], values, np.nan)
    for j in range(values.shape[1]):
        finite = np.flatnonzero(np.all(np.isfinite(values[:, j]), axis=1))
        holes = np.flatnonzero(active[:, j] & ~np.all(np.isfinite(out[:, j]), axis=1))
        if holes.size and finite.size:
            after = np.clip(np.searchsorted(finite, holes), 0, finite.size - 1)
            before = np.clip(after - 1, 0, finite.size - 1)
            pick = np.where(
                np.abs(finite[before] - holes) <= np.abs(finite[after] - holes), finite[before], finite[after]
            )
            out[holes, j] = values[pick, j]
    return out


def interp_valid(t_raw: FloatArray, values: FloatArray, t: FloatArray) -> FloatArray:
    """Interpolation of (n, k, 3) rows that may be NaN: each track from its finite samples only.

    Args:
        t_raw: the samples' times [s] (n,).
        values: the samples (n, k, 3), NaN rows where missing.
        t: the times wanted [s] (m,).

    Returns:
        (m, k, 3); a track without any finite sample stays NaN.
    """
    out = np.full((len(t), values.shape[1], values.shape[2]), np.nan)
    for j in range(values.shape[1]):
        ok = np.all(np.isfinite(values[:, j]), axis=1)
        if ok.sum() >= 1:
            out[:, j] = interp_rows(t_raw[ok], values[ok, j], t)
    return out


def hysteresis(signal: FloatArray, on: float, off: float) -> BoolArray:
    """Per column: True from where the signal passes ``on`` until it drops below ``off``.

    A 1-D signal gives a 1-D mask.

    Args:
        signal: the signal (n,) or (n, c).
        on: the level above which it switches on.
        off: the level below which it switches off, at most ``on``.

    Returns:
        The mask, shaped as ``signal``.
    """
    if signal.ndim == 1:
        return hysteresis(signal[:, None], on, off)[:, 0]
    # The state is that of the last sample above ``on`` (True) or below ``off`` (False).
    events = np.where(signal > on, 1, np.where(signal < off, -1, 0))
    rows = np.arange(signal.shape[0])[:, None]
    last = np.maximum.accumulate(np.where(events != 0, rows, 0), axis=0)
    return np.take_along_axis(events, last, axis=0) == 1


def refine_runs(mask: BoolArray, speed: FloatArray) -> BoolArray:
    """Each run of ``mask`` re-bounded where ``speed`` crosses half the run's median speed.

    The smoothed speed of a motion that starts or stops at once rises or falls symmetrically
    about that instant, so the half-plateau crossing finds it, where the hysteresis
    thresholds (set for noise) find it early or late.

    Args:
        mask: the runs found by thresholds (n,).
        speed: the speed they came from (n,).

    Returns:
        The re-bounded mask (n,).
    """
    out = np.zeros_like(mask)
    for start, stop in true_runs(mask):
        half = 0.5 * float(np.median(speed[start:stop]))
        # A sample on the very instant (exactly half speed) opens the run, never extends it.
        rises, stays = half * (1 - 1e-6), half * (1 + 1e-6)
        low, high = start, stop
        while low > 0 and speed[low - 1] >= rises:
            low -= 1
        while low < high - 1 and speed[low] < rises:
            low += 1
        while high < len(speed) and speed[high] > stays:
            high += 1
        while high > low + 1 and speed[high - 1] <= stays:
            high -= 1
        out[low:high] = True
    return out


def drop_short_travel(mask: BoolArray, speed: FloatArray, dt_s: float, min_travel_m: float) -> BoolArray:
    """``mask`` without the runs over which ``speed`` integrates to less than ``min_travel_m``.

    A fingertip that creeps a fraction of a millimetre while the hand holds still (its
    servo following a jittering glove) moves, but does not slide in the sense of the
    skill: the contact stays where it was.

    Args:
        mask: the runs (n,).
        speed: the speed during them [m/s] (n,).
        dt_s: the sample period [s].
        min_travel_m: the least distance a run must cover [m].

    Returns:
        The mask with the short runs False (n,).
    """
    out = mask.copy()
    for start, stop in true_runs(mask):
        if float(np.sum(speed[start:stop])) * dt_s < min_travel_m:
            out[start:stop] = False
    return out


def true_runs(mask: BoolArray) -> list[tuple[int, int]]:
    """The [start, stop) index ranges where ``mask`` is True.

    Args:
        mask: a boolean mask (n,).

    Returns:
        ``(start, stop)`` pairs, in order.
    """
    edges = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    return list(zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1), strict=True))


def debounce(mask: BoolArray, min_run: int) -> BoolArray:
    """``mask`` without runs (of either value) shorter than ``min_run`` samples inside it.

    Args:
        mask: a boolean mask (n,).
        min_run: the shortest run kept [samples].

    Returns:
        The mask (n,).
    """
    return debounce_codes(mask.astype(np.uint8), min_run).astype(bool)


def debounce_codes(codes: NDArray[np.uint8], min_run: int) -> NDArray[np.uint8]:
    """Runs shorter than ``min_run`` take the value of the run before them (the first: after).

    Args:
        codes: integer codes (n,).
        min_run: the shortest run kept [samples].

    Returns:
        The codes (n,).
    """
    out = codes.copy()
    changed = True
    while changed:
        changed = False
        bounds = np.flatnonzero(np.diff(out)) + 1
        starts = np.concatenate([[0], bounds])
        stops = np.concatenate([bounds, [len(out)]])
        if len(starts) == 1:
            break
        for start, stop in zip(starts, stops, strict=True):
            if stop - start < min_run:
                out[start:stop] = out[start - 1] if start > 0 else out[stop]
                changed = True
                break
    return out


def derivative(values: FloatArray, dt_s: float, smooth_s: float) -> FloatArray:
    """d/dt of (m, d) samples by a Savitzky–Golay fit (central differences on short runs).

    Args:
        values: the samples (m, d).
        dt_s: the sample period [s].
        smooth_s: the fit's window [s].

    Returns:
        The time derivative (m, d), per second.
    """
    return _savgol(values, dt_s, smooth_s, deriv=1, polyorder=2)


def speed_noise(values: FloatArray, dt_s: float, smooth_s: float) -> float:
    """The noise [m/s] that jitter of (m, 3) positions puts on their :func:`derivative`'s speed.

    The jitter's σ per axis comes from the second differences (white noise gives them a
    variance of 6σ², smooth motion next to none), robustly through their median absolute
    deviation; the derivative filter's gain is the norm of its coefficients.

    Args:
        values: positions (m, 3) [m].
        dt_s: the sample period [s].
        smooth_s: the derivative's window [s].

    Returns:
        The speed noise [m/s]; 0 for fewer than 8 samples.
    """
    if len(values) < 8:
        return 0.0
    second = np.diff(values, n=2, axis=0)
    mad = np.median(np.abs(second - np.median(second, axis=0)), axis=0)
    sigma = 1.4826 * mad / np.sqrt(6.0)
    window = savgol_window(len(values), dt_s, smooth_s)
    if window < 5:
        gain = 1.0 / (np.sqrt(2.0) * dt_s)
    else:
        gain = float(np.linalg.norm(savgol_coeffs(window, 2, deriv=1, delta=dt_s)))
    return float(np.linalg.norm(sigma) * gain)


def smooth(values: FloatArray, dt_s: float, smooth_s: float) -> FloatArray:
    """(m, d) samples smoothed by the same Savitzky–Golay fit.

    Args:
        values: the samples (m, d).
        dt_s: the sample period [s].
        smooth_s: the fit's window [s].

    Returns:
        The smoothed samples (m, d).
    """
    return _savgol(values, dt_s, smooth_s, deriv=0, polyorder=2)


def savgol_window(n: int, dt_s: float, smooth_s: float) -> int:
    """An odd Savitzky–Golay window of about ``smooth_s`` that fits in ``n`` samples.

    Args:
        n: the samples available.
        dt_s: the sample period [s].
        smooth_s: the window wanted [s].

    Returns:
        The window's length in samples (odd, at least 1).
    """
    window = min(round(smooth_s / dt_s) | 1, n if n % 2 else n - 1)
    return max(window, 1)


def second_derivative(values: FloatArray, dt_s: float, smooth_s: float) -> FloatArray:
    """d²/dt² of (m, d) samples by a cubic Savitzky–Golay fit (differences twice on short runs).

    Args:
        values: the samples (m, d).
        dt_s: the sample period [s].
        smooth_s: the fit's window [s].

    Returns:
        The second time derivative (m, d), per second squared.
    """
    return _savgol(values, dt_s, smooth_s, deriv=2, polyorder=3)


def _savgol(values: FloatArray, dt_s: float, smooth_s: float, *, deriv: int, polyorder: int) -> FloatArray:
    """The Savitzky–Golay fit's ``deriv``-th derivative; central differences where the run is short."""
    window = savgol_window(len(values), dt_s, smooth_s)
    if window < 5:
        out = values.copy()
        for _ in range(deriv):
            out = np.gradient(out, dt_s, axis=0) if len(out) > 1 else np.zeros_like(out)
        return out
    return np.asarray(
        savgol_filter(values, window, polyorder, deriv=deriv, delta=dt_s, axis=0, mode="interp")
    )


def merge_close_transitions(states: NDArray[np.uint8], window: int) -> NDArray[np.uint8]:
    """Move transitions of different tracks that lie closer than ``window`` samples onto one sample.

    Transitions are chained into clusters while each is within ``window`` samples of the
    last; every track's transitions in a cluster move to the cluster's median sample. Two
    fingers that hand over (one stops sliding as the next starts), or the fingers of one
    roll whose speeds die down one after another, then make one phase boundary instead of
    a sliver phase between them; a track's own blip inside a cluster vanishes.

    Args:
        states: per-sample state codes of each track (n, k).
        window: the largest gap within a cluster [samples], exclusive.

    Returns:
        The codes with the clustered transitions moved (n, k).
    """
    out = states.copy()
    times = sorted(
        {int(i) for j in range(states.shape[1]) for i in np.flatnonzero(np.diff(states[:, j])) + 1}
    )
    clusters: list[list[int]] = []
    for i in times:
        if clusters and i - clusters[-1][-1] < window:
            clusters[-1].append(i)
        else:
            clusters.append([i])
    for cluster in clusters:
        if len(cluster) < 2:
            continue
        target = int(np.median(cluster))
        for j in range(states.shape[1]):
            for i in cluster:
                before, after = states[i - 1, j], states[i, j]
                if before == after:
                    continue
                if i > target:
                    out[target:i, j] = after
                else:
                    out[i:target, j] = before
    return out
