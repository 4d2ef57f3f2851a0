"""The executor's compiled period against the numpy law it replaced, bit for bit."""

from __future__ import annotations

import numpy as np
import pytest

from dexskill.devices.tactile import COLUMNS, NEWTONS_PER_COUNT, ROWS
from dexskill.skills.execute_kernels import after_step, control_period, texel_sum


def _pads(rng: np.random.Generator) -> tuple[np.ndarray, ...]:
    counts = rng.integers(0, 4096, size=(4, ROWS, COLUMNS)) * (rng.random((4, ROWS, COLUMNS)) < 0.6)
    return tuple(counts[k] * NEWTONS_PER_COUNT for k in range(4))


@pytest.mark.parametrize("seed", range(5))
def test_the_texel_sum_is_numpys_to_the_last_bit(seed: int) -> None:
    rng = np.random.default_rng(seed)
    for forces in _pads(rng):
        expected = np.where(forces > 0.01, forces, 0.0).reshape(1, -1).sum(axis=1)[0]
        assert texel_sum(forces, 0.01) == expected


def _numpy_period(
    state: dict, pads_n: tuple, rows: np.ndarray, active, target, support, pads, q_nom, pushes, fingers, floor
):
    """The executor's period as it was written in numpy (before the kernel)."""
    press, was_active, touch_since = state["press"], state["was_active"], state["touch_since"]
    texels = np.stack([pads_n[k] for k in rows]).reshape(len(rows), -1)
    measured = np.where(texels > 0.01, texels, 0.0).sum(axis=1)
    starting = active & ~was_active
    press[starting] = 0.5
    touch_since[starting] = state["t"]
    press[~active] = 0.0
    touch_since[~active] = np.inf
    goal = target.copy()
    cols = np.flatnonzero(support)
    leading = active & ~support
    if cols.size and leading.any() and active[cols].all():
        push = (measured[leading, None] * -pads[leading]).sum(axis=0)
        goal[cols] = max(float(push @ pads[cols[0]]), floor * float(target[cols[0]]))
    press += np.where(active, 0.05 * (goal - measured), 0.0)
    np.clip(press, 0.0, 20.0, out=press)
    q_cmd = q_nom.copy()
    for col in np.flatnonzero(active):
        q_cmd[4 * fingers[col] : 4 * fingers[col] + 4] += pushes[col] * press[col]
    return measured, goal, np.clip(q_cmd, -0.5, 1.6)


@pytest.mark.parametrize("seed", range(5))
def test_the_compiled_period_is_the_numpy_law(seed: int) -> None:
    rng = np.random.default_rng(seed)
    floor = 0.5 if seed % 2 else 1.0  # the support's share of its target (TransferPlan.support_floor)
    cols = 4
    fingers = np.array([0, 1, 2, 3], dtype=np.intp)
    support = np.array([False, False, False, True])
    state = {
        "press": rng.uniform(0, 5, cols),
        "was_active": rng.random(cols) < 0.5,
        "touch_since": np.full(cols, np.inf),
        "t": 0.3,
    }
    mine = {k: v.copy() if isinstance(v, np.ndarray) else v for k, v in state.items()}
    lower, upper = np.full(16, -0.5), np.full(16, 1.6)
    record = np.zeros((1, 4, cols))
    for _ in range(20):
        pads_n = _pads(rng)
        active = rng.random(cols) < 0.8
        target = rng.uniform(0.5, 4.0, cols)
        pads = rng.normal(size=(cols, 3))
        q_nom = rng.uniform(-0.6, 1.7, 16)
        pushes = rng.normal(scale=0.05, size=(cols, 4))
        support_on = bool((active & ~support).any() and active[support].all())
        measured_ref, goal_ref, q_ref = _numpy_period(
            state, pads_n, fingers, active, target, support, pads, q_nom, pushes, fingers, floor
        )
        measured, goal, q_cmd = np.zeros(cols), np.zeros(cols), np.zeros(16)
        control_period(
            mine["t"],
            pads_n,
            fingers,
            0.01,
            active,
            target,
            support,
            support_on,
            floor,
            pads,
            0.5,
            0.05,
            0.0,
            20.0,
            q_nom,
            pushes,
            fingers,
            lower,
            upper,
            mine["press"],
            mine["was_active"],
            mine["touch_since"],
            measured,
            goal,
            q_cmd,
            0,
            record,
        )
        state["was_active"] = active
        np.testing.assert_array_equal(measured, measured_ref)
        np.testing.assert_array_equal(goal, goal_ref)
        np.testing.assert_array_equal(q_cmd, q_ref)
        np.testing.assert_array_equal(mine["press"], state["press"])
        np.testing.assert_array_equal(mine["touch_since"], state["touch_since"])
        np.testing.assert_array_equal(record[0, 3], state["press"])
        np.testing.assert_array_equal(record[0, 1], np.where(active, target, 0.0))


def test_a_contact_is_lost_after_staying_low_while_carried() -> None:
    active = np.array([True, True, False])
    measured = np.array([1.0, 0.01, 0.0])
    low_since = np.full(3, np.nan)
    settled = np.zeros((1, 3), dtype=bool)
    touch = np.array([0.0, 0.0, np.inf])
    assert after_step(1.0, 1.003, True, active, measured, touch, 0.2, 0.05, 0.25, low_since, 0, settled) == -1
    assert low_since[1] == 1.0 and np.isnan(low_since[0])
    assert settled[0].tolist() == [True, True, False]
    assert after_step(1.2, 1.203, True, active, measured, touch, 0.2, 0.05, 0.25, low_since, 0, settled) == -1
    assert after_step(1.25, 1.253, True, active, measured, touch, 0.2, 0.05, 0.25, low_since, 0, settled) == 1
    # Not carried: the clock of a low contact does not run.
    fresh = np.full(3, np.nan)
    assert after_step(9.0, 9.003, False, active, measured, touch, 0.2, 0.05, 0.25, fresh, 0, settled) == -1
    assert np.isnan(fresh).all()
