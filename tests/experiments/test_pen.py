"""The pen skill of seed 000 §3.2/§4.2 against the paper's numbers and the physics."""

import numpy as np
import pytest
from scipy.optimize import linprog

from dexskill.core import ConfigError
from dexskill.experiments import PenScenario, solve_pen
from dexskill.grasp import Method

R = 0.01


def eq14_W_transpose(phi: np.ndarray, r: float) -> np.ndarray:
    """W(t)ᵀ exactly as printed in eq. 14 (12 x 6), typed in as an independent reference."""
    p1, p2, p3, p4 = phi
    return np.array(
        [
            [0, -1, 0, 0, 0, p1],
            [1, 0, 0, 0, 0, -r],
            [0, 0, 1, r, p1, 0],
            [0, 1, 0, 0, 0, -p2],
            [1, 0, 0, 0, 0, r],
            [0, 0, 1, -r, p2, 0],
            [0, 1, 0, 0, 0, p3],
            [1, 0, 0, 0, 0, r],
            [0, 0, 1, -r, -p3, 0],
            [0, -1, 0, 0, 0, -p4],
            [1, 0, 0, 0, 0, -r],
            [0, 0, 1, r, -p4, 0],
        ],
        dtype=float,
    )


@pytest.fixture(scope="module")
def paper() -> object:
    return solve_pen(PenScenario(), dt_s=0.01)


def test_geometry_built_W_matches_eq14() -> None:
    scenario = PenScenario()
    t = np.array([0.0, 0.4, 1.7, 2.5, 3.9, 4.5])
    W = scenario.wrench_matrices(t)
    phi = scenario.phi(t)
    for k in range(len(t)):
        assert np.allclose(W[k].T, eq14_W_transpose(phi[k], R), atol=1e-15)


def test_phi_follows_the_text_every_finger_moves_towards_minus_x() -> None:
    scenario = PenScenario()
    phi = scenario.phi(np.array([0.0, 1.0, 2.0, 3.0, 4.0, 4.5]))
    assert np.allclose(phi[0], [0.03, 0.02, 0.02, 0.03])
    assert np.allclose(phi[-1], [0.04, 0.03, 0.01, 0.02])  # 1,2 at x = −φ grow; 3,4 at x = +φ shrink
    x = scenario.positions(np.array([0.0, 4.5]))[:, :, 0]
    assert np.allclose(x[1] - x[0], -0.01)


def test_every_sample_is_in_equilibrium_inside_the_cones(paper) -> None:  # type: ignore[no-untyped-def]
    tr = paper.trajectory
    mu = 0.25
    assert tr.all_optimal
    assert tr.residual.max() <= 1e-9
    c = tr.c.reshape(-1, 4, 3)
    normal, tangential = c[:, :, 0], c[:, :, 1:]
    assert np.all(normal >= 0.1 - 1e-12)
    assert np.all(np.abs(tangential) <= mu * normal[:, :, None] + 1e-12)  # eqs. 19–22
    for k, finger in enumerate(paper.sliding):
        if finger is None:
            continue
        i = finger - 1
        # sliding: on the boundary, friction on the pen along −x (the finger moves −x)
        assert c[k, i, 1] == pytest.approx(-mu * c[k, i, 0], abs=1e-12)
        assert c[k, i, 2] == pytest.approx(0.0, abs=1e-12)


def test_total_normal_force_is_the_optimum(paper) -> None:  # type: ignore[no-untyped-def]
    """An independent LP on eq. 14's printed matrix gives the same Σ c_n at every 5th sample."""
    tr = paper.trajectory
    mu, f = 0.25, np.array([0, -1.0, 0, 0, 0, 0])
    for k in range(0, len(tr.t_s), 5):
        W = eq14_W_transpose(paper.phi_m[k], R).T
        rows = []
        for i in range(4):
            for axis in (1, 2):
                for sign in (1.0, -1.0):
                    row = np.zeros(12)
                    row[3 * i + axis], row[3 * i] = sign, -mu
                    rows.append(row)
        A_eq, b = [W], list(-f)
        finger = paper.sliding[k]
        if finger is not None:
            i = finger - 1
            slide = np.zeros((2, 12))
            slide[0, 3 * i + 1], slide[0, 3 * i] = 1.0, mu  # c_x = −μ c_n
            slide[1, 3 * i + 2] = 1.0
            A_eq.append(slide)
            b += [0.0, 0.0]
        cost = np.zeros(12)
        cost[::3] = 1.0
        bounds = [(0.1, None) if j % 3 == 0 else (None, None) for j in range(12)]
        res = linprog(
            cost, A_ub=np.array(rows), b_ub=np.zeros(16), A_eq=np.vstack(A_eq), b_eq=b, bounds=bounds
        )
        assert res.status == 0
        assert tr.total_normal[k] == pytest.approx(res.fun, abs=1e-9)


def test_paper_values_while_finger_1_slides(paper) -> None:  # type: ignore[no-untyped-def]
    tr = paper.trajectory
    rows = [k for k, s in enumerate(paper.sliding) if s == 1]
    assert len(rows) == 100
    c = tr.c[rows]
    assert np.allclose(c[:, 0], 0.1, atol=1e-12)  # c1
    assert np.allclose(c[:, 9], 0.1, atol=1e-12)  # c10
    assert np.allclose(c[:, 1], -0.025, atol=1e-12)  # c2
    assert np.allclose(tr.total_normal[rows], 1.4, atol=1e-12)


def test_one_solver_instance_per_sliding_phase(paper) -> None:  # type: ignore[no-untyped-def]
    assert paper.trajectory.n_builds == 5  # four sliding phases and the final sticking one


def test_socp_is_no_looser_than_the_papers_box() -> None:
    lp = solve_pen(PenScenario(), dt_s=0.05)
    socp = solve_pen(PenScenario(), dt_s=0.05, method=Method.SOCP)
    assert socp.trajectory.all_optimal
    assert socp.trajectory.residual.max() <= 1e-9
    assert np.all(socp.trajectory.total_normal >= lp.trajectory.total_normal - 1e-7)
    assert np.all(socp.trajectory.friction_margin >= -1e-7)


def test_sliding_friction_scales_with_mu() -> None:
    """c2 = −μ f0 while finger 1 slides, whatever μ is."""
    for mu in (0.1, 0.5):
        result = solve_pen(PenScenario(mu=mu), dt_s=0.25)
        k = result.sliding.index(1)
        assert result.trajectory.c[k, 1] == pytest.approx(-mu * 0.1, abs=1e-12)


def test_a_finger_sliding_off_the_pen_is_rejected() -> None:
    with pytest.raises(ConfigError, match="slides off the pen"):
        PenScenario(alpha_m_s=(0.05, 0.01, 0.01, 0.01))
    with pytest.raises(ConfigError, match="t_switch_s: must not decrease"):
        PenScenario(t_switch_s=(0.0, 2.0, 1.0, 3.0, 4.0))
