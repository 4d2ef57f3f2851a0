"""The executor's per-period controller in numba (the law: :mod:`dexskill.skills.execute`).

A period's control is a few dozen operations on arrays of three or four contacts, which
numpy spends most of its time dispatching; written out here, one call does the period
before the physics step and one the bookkeeping after it. Sums keep numpy's order, so
the runs match the numpy loop they replace to the last bit.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from dexskill.sim.jit import compiled

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]
IntArray = NDArray[np.intp]


@compiled
def texel_sum(forces_n: FloatArray, threshold_n: float) -> float:
    """A pad's force over its texels above ``threshold_n``, summed in numpy's pairwise order [N].

    Args:
        forces_n: the pad's texel forces [N] (rows, columns), C-contiguous.
        threshold_n: texels at or below this count as zero [N].

    Returns:
        The sum, bit for bit what ``np.where(f > t, f, 0).sum()`` gives for up to 128 texels.
    """
    flat = forces_n.ravel()
    n = flat.size
    if n < 8:
        total = 0.0
        for k in range(n):
            total += flat[k] if flat[k] > threshold_n else 0.0
        return total
    acc = np.empty(8)
    for k in range(8):
        acc[k] = flat[k] if flat[k] > threshold_n else 0.0
    whole = n - n % 8
    for k in range(8, whole, 8):
        for j in range(8):
            acc[j] += flat[k + j] if flat[k + j] > threshold_n else 0.0
    total = ((acc[0] + acc[1]) + (acc[2] + acc[3])) + ((acc[4] + acc[5]) + (acc[6] + acc[7]))
    for k in range(whole, n):
        total += flat[k] if flat[k] > threshold_n else 0.0
    return total


@compiled
def control_period(
    t_s: float,
    pad_forces_n: tuple[FloatArray, FloatArray, FloatArray, FloatArray],
    pad_rows: IntArray,
    threshold_n: float,
    active: BoolArray,
    target_n: FloatArray,
    support: BoolArray,
    support_on: bool,
    support_floor: float,
    pads: FloatArray,
    touch_force_n: float,
    gain: float,
    press_min_n: float,
    press_max_n: float,
    q_nominal: FloatArray,
    pushes: FloatArray,
    finger_of_column: IntArray,
    lower: FloatArray,
    upper: FloatArray,
    press_n: FloatArray,
    was_active: BoolArray,
    touch_since_s: FloatArray,
    measured_n: FloatArray,
    goal_n: FloatArray,
    q_command: FloatArray,
    row: int,
    record_n: FloatArray,
) -> None:
    """One period's control before the physics step, in place: tactile force, press, joint command.

    Args:
        t_s: the period's time [s].
        pad_forces_n: the four pads' texel forces [N], each (rows, columns).
        pad_rows: the pad of each plan column (c,).
        threshold_n: texels at or below this count as zero [N].
        active: whether each column touches in this period (c,).
        target_n: each column's force target [N] (c,).
        support: whether each column is the support (the thumb) (c,).
        support_on: the support follows the leading fingers in this period.
        support_floor: the share of its target the support keeps however little they push [-].
        pads: the pads' outward normals in the palm frame, from the joints (c, 3).
        touch_force_n: the press a column starts with [N].
        gain: the press's growth per newton of force error per period [-].
        press_min_n, press_max_n: the press's range [N].
        q_nominal: the plan's joints at this period [rad] (16,).
        pushes: each column's joint offset per newton of press [rad/N] (c, 4).
        finger_of_column: each column's finger, 0 … 3 (c,).
        lower, upper: the joint limits [rad] (16,).
        press_n: each column's press [N] (c,), updated.
        was_active: the last period's ``active`` (c,), updated to this one's.
        touch_since_s: when each column's contact began [s], inf when not touching (c,), updated.
        measured_n: each column's tactile force [N] (c,), written.
        goal_n: each column's force goal [N] (c,), written.
        q_command: the joint command [rad] (16,), written.
        row: the period's row of ``record_n``.
        record_n: per period, the columns' measured force, target and goal (zero where not
            touching) and press [N] (n, 4, c); row ``row`` written.
    """
    cols = active.size
    for c in range(cols):
        measured_n[c] = texel_sum(pad_forces_n[pad_rows[c]], threshold_n)
        if active[c] and not was_active[c]:
            press_n[c] = touch_force_n
            touch_since_s[c] = t_s
        if not active[c]:
            press_n[c] = 0.0
            touch_since_s[c] = np.inf
        goal_n[c] = target_n[c]
    if support_on:
        push = np.zeros(3)
        for c in range(cols):
            if active[c] and not support[c]:
                for k in range(3):
                    push[k] += measured_n[c] * -pads[c, k]
        first = -1
        for c in range(cols):
            if support[c]:
                first = c
                break
        along = 0.0
        for k in range(3):
            along += push[k] * pads[first, k]
        value = max(along, support_floor * target_n[first])
        for c in range(cols):
            if support[c]:
                goal_n[c] = value
    for c in range(cols):
        if active[c]:
            press_n[c] += gain * (goal_n[c] - measured_n[c])
        press_n[c] = min(max(press_n[c], press_min_n), press_max_n)
        was_active[c] = active[c]
    q_command[:] = q_nominal
    for c in range(cols):
        if active[c]:
            base = 4 * finger_of_column[c]
            for j in range(4):
                q_command[base + j] += pushes[c, j] * press_n[c]
    for j in range(q_command.size):
        q_command[j] = min(max(q_command[j], lower[j]), upper[j])
    for c in range(cols):
        record_n[row, 0, c] = measured_n[c]
        record_n[row, 1, c] = target_n[c] if active[c] else 0.0
        record_n[row, 2, c] = goal_n[c] if active[c] else 0.0
        record_n[row, 3, c] = press_n[c]


@compiled
def after_step(
    t_s: float,
    now_s: float,
    carried: bool,
    active: BoolArray,
    measured_n: FloatArray,
    touch_since_s: FloatArray,
    settle_s: float,
    lost_n: float,
    lost_s: float,
    low_since_s: FloatArray,
    row: int,
    settled: BoolArray,
) -> int:
    """A period's bookkeeping after the physics step: settled contacts and a lost one.

    Args:
        t_s: the period's time before the step [s].
        now_s: the time after it [s].
        carried: whether the hand carries the object; only then can a contact be lost.
        active: whether each column touches (c,).
        measured_n: each column's tactile force [N] (c,).
        touch_since_s: when each column's contact began [s], inf when not touching (c,).
        settle_s: a contact has settled once it has touched this long [s].
        lost_n: below this force a touching column is low [N].
        lost_s: how long a column stays low before its contact counts as lost [s].
        low_since_s: when each column went low [s], NaN when it is not (c,), updated while carried.
        row: the period's row of ``settled``.
        settled: per period, whether each column has settled (n, c); row ``row`` written.

    Returns:
        The first lost column's index, or -1 when none is lost.
    """
    gone = -1
    for c in range(active.size):
        settled[row, c] = active[c] and now_s - touch_since_s[c] >= settle_s
        if not carried:
            continue
        low = active[c] and measured_n[c] < lost_n
        if low:
            if np.isnan(low_since_s[c]):
                low_since_s[c] = t_s
            if gone < 0 and t_s - low_since_s[c] >= lost_s:
                gone = c
        else:
            low_since_s[c] = np.nan
    return gone
