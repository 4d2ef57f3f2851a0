"""Benchmark of the internal-force solvers against cvxpy and scipy's linprog.

The problem: four point contacts with friction on the equator of a sphere of
radius r = 0.04 m, at (±r, 0, 0) and (0, ±r, 0) with inward normals, mu = 0.5,
f0 = 0.1 N, holding a 1 N weight (f = [0, 0, -1, 0, 0, 0]): 12 unknowns.
Every timed solve gets a new external wrench (f plus a small random force), so
it re-solves the same parametrised problem with changed data, after 20
warm-up solves. A second part times the pen skill's trajectory of 1000
samples.

Run it as ``.venv/bin/python bench/bench_force_solvers.py [--repeats N] [--out FILE.json]``
(``make bench``). docs/benchmarks.md reports and explains the results.
"""

from __future__ import annotations

import argparse
import datetime as dt
import gc
import json
import os
import platform
import sys
import time
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from importlib import metadata
from pathlib import Path
from typing import Any
from unittest import mock

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import linprog

import dexskill.grasp.trajectory as trajectory_module
from dexskill.experiments.pen import PenScenario
from dexskill.grasp import (
    Contact,
    ContactLimits,
    ContactModel,
    ForceOptimizer,
    ForceSolution,
    Method,
    SolveStatus,
    solve_trajectory,
    wrench_matrix,
)

RADIUS_M = 0.04
MU = 0.5
MIN_NORMAL_N = 0.1
WEIGHT = np.array([0.0, 0.0, -1.0, 0.0, 0.0, 0.0])
PERTURB_N = 0.05
"""Standard deviation of the random force added to each wrench component fx, fy, fz [N]."""
WARMUP = 20
AGREE_TOL = 1e-6

TARGET_SOLVE_US = 100.0
TARGET_VS_CVXPY = 10.0
TARGET_TRAJECTORY_S = 0.15
TRAJECTORY_SAMPLES = 1000
TRAJECTORY_RUNS = 5


# --------------------------------------------------------------------------- problem


def sphere_contacts() -> tuple[Contact, ...]:
    """The four equator contacts, inward normals, default tangents."""
    positions = [
        (RADIUS_M, 0.0, 0.0),
        (-RADIUS_M, 0.0, 0.0),
        (0.0, RADIUS_M, 0.0),
        (0.0, -RADIUS_M, 0.0),
    ]
    return tuple(
        Contact(
            position=np.array(p),
            normal=-np.array(p) / RADIUS_M,
            model=ContactModel.POINT_FRICTION,
            mu=MU,
            min_normal=MIN_NORMAL_N,
        )
        for p in positions
    )


def random_wrenches(count: int, seed: int) -> NDArray[np.float64]:
    """``count`` external wrenches: the weight plus a random force, shape (count, 6)."""
    rng = np.random.default_rng(seed)
    out = np.tile(WEIGHT, (count, 1))
    out[:, :3] += rng.normal(0.0, PERTURB_N, size=(count, 3))
    return out


@dataclass(frozen=True)
class Layout:
    """Where the normal and tangential intensities sit in c (3 per contact)."""

    normal: NDArray[np.intp]
    t1: NDArray[np.intp]
    t2: NDArray[np.intp]

    @classmethod
    def of(cls, limits: ContactLimits) -> Layout:
        normal = np.asarray(limits.normal_index(), dtype=np.intp)
        return cls(normal=normal, t1=normal + 1, t2=normal + 2)


# --------------------------------------------------------------------------- timing


@dataclass
class Timing:
    """Per-call wall times [µs] of one case and the value each call returned."""

    name: str
    times_us: NDArray[np.float64]
    values: NDArray[np.float64]
    notes: str = ""

    @property
    def median_us(self) -> float:
        return float(np.median(self.times_us))

    @property
    def p90_us(self) -> float:
        return float(np.percentile(self.times_us, 90))


@contextmanager
def gc_paused() -> Iterator[None]:
    """No garbage collection inside a timed loop (as `timeit` does)."""
    enabled = gc.isenabled()
    gc.collect()
    gc.disable()
    try:
        yield
    finally:
        if enabled:
            gc.enable()


def time_calls(
    name: str,
    solve: Callable[[NDArray[np.float64]], float],
    wrenches: NDArray[np.float64],
    notes: str = "",
) -> Timing:
    """Warm up on the first `WARMUP` wrenches, then time one call per remaining wrench."""
    for f in wrenches[:WARMUP]:
        solve(f)
    timed = wrenches[WARMUP:]
    times = np.empty(len(timed))
    values = np.empty(len(timed))
    clock = time.perf_counter_ns
    with gc_paused():
        for k, f in enumerate(timed):
            start = clock()
            value = solve(f)
            times[k] = (clock() - start) / 1e3
            values[k] = value
    return Timing(name, times, values, notes)


# --------------------------------------------------------------------------- cases


def _optimal_value(solution: ForceSolution) -> float:
    if solution.status is not SolveStatus.OPTIMAL:
        raise RuntimeError(f"dexskill: {solution.method.value} solve not optimal: {solution.status}")
    return solution.objective_value


def dexskill_matrix_case(
    method: Method, W: NDArray[np.float64], limits: ContactLimits
) -> Callable[[NDArray[np.float64]], float]:
    """`ForceOptimizer.solve_matrix` with W and the limits built once, the optimizer reused."""
    optimizer = ForceOptimizer(method)

    def solve(f: NDArray[np.float64]) -> float:
        return _optimal_value(optimizer.solve_matrix(W, f, limits))

    return solve


def dexskill_contacts_case(
    method: Method, contacts: Sequence[Contact]
) -> Callable[[NDArray[np.float64]], float]:
    """`ForceOptimizer.solve` from Contact values: W and the limits are rebuilt on every call."""
    optimizer = ForceOptimizer(method)

    def solve(f: NDArray[np.float64]) -> float:
        return _optimal_value(optimizer.solve(contacts, f))

    return solve


def cvxpy_case(
    method: Method, W: NDArray[np.float64], layout: Layout, solver: str
) -> Callable[[NDArray[np.float64]], float]:
    """The same problem in cvxpy with f as a Parameter, re-solved for every new f."""
    import cvxpy as cp

    c = cp.Variable(W.shape[1])
    f_par = cp.Parameter(6)
    cn, ct1, ct2 = c[layout.normal], c[layout.t1], c[layout.t2]
    constraints = [W @ c == -f_par, cn >= MIN_NORMAL_N]
    if method is Method.LP:
        # The paper's box cones |c_t1| <= mu c_n, |c_t2| <= mu c_n (eqs. 19-22).
        constraints += [ct1 <= MU * cn, -ct1 <= MU * cn, ct2 <= MU * cn, -ct2 <= MU * cn]
    else:
        # Exact Coulomb cones ||(c_t1, c_t2)|| <= mu c_n, one per contact.
        constraints.append(cp.SOC(MU * cn, cp.vstack([ct1, ct2]), axis=0))
    problem = cp.Problem(cp.Minimize(cp.sum(cn)), constraints)
    if not problem.is_dpp():
        raise RuntimeError("cvxpy: the parametrised problem is not DPP")

    def solve(f: NDArray[np.float64]) -> float:
        f_par.value = f
        value = problem.solve(solver=solver)
        if problem.status != cp.OPTIMAL:
            raise RuntimeError(f"cvxpy {solver}: status {problem.status}")
        return float(value)

    return solve


def linprog_case(W: NDArray[np.float64], layout: Layout) -> Callable[[NDArray[np.float64]], float]:
    """The LP with box cones on scipy.optimize.linprog(method="highs"), set up anew per call."""
    n = W.shape[1]
    rows: list[NDArray[np.float64]] = []
    for tangent in (layout.t1, layout.t2):
        for sign in (1.0, -1.0):
            for j, i_n in enumerate(layout.normal):
                row = np.zeros(n)
                row[tangent[j]], row[i_n] = sign, -MU
                rows.append(row)
    A_ub = np.array(rows)
    b_ub = np.zeros(len(rows))
    cost = np.zeros(n)
    cost[layout.normal] = 1.0
    bounds: list[tuple[float | None, float | None]] = [(None, None)] * n
    for i_n in layout.normal:
        bounds[i_n] = (MIN_NORMAL_N, None)

    def solve(f: NDArray[np.float64]) -> float:
        res = linprog(cost, A_ub=A_ub, b_ub=b_ub, A_eq=W, b_eq=-f, bounds=bounds, method="highs")
        if res.status != 0 or res.fun is None:
            raise RuntimeError(f"linprog: {res.message}")
        return float(res.fun)

    return solve


def cvxpy_lp_solver() -> str:
    import cvxpy as cp

    return "HIGHS" if "HIGHS" in cp.installed_solvers() else "CLARABEL"


# --------------------------------------------------------------------------- trajectory


class _RebuildPerSample(ForceOptimizer):
    """A ForceOptimizer that builds a new one for every sample (the baseline)."""

    def solve_matrix(self, W: ArrayLike, wrench: ArrayLike, limits: ContactLimits) -> ForceSolution:
        self.n_builds += 1
        return ForceOptimizer(self.method, self.objective, facets=self.facets).solve_matrix(W, wrench, limits)


@dataclass
class TrajectoryTiming:
    name: str
    seconds: list[float] = field(default_factory=list)
    n_builds: int = 0
    total_normal: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0))

    @property
    def best_s(self) -> float:
        return min(self.seconds)

    @property
    def median_s(self) -> float:
        return float(np.median(self.seconds))


def time_trajectory(name: str, rebuild: bool, runs: int) -> TrajectoryTiming:
    """The pen skill over 1000 samples, end to end: W(t), G(t), c(t)."""
    scenario = PenScenario()
    t = np.linspace(0.0, scenario.duration_s, TRAJECTORY_SAMPLES)
    result = TrajectoryTiming(name)
    patch = (
        mock.patch.object(trajectory_module, "ForceOptimizer", _RebuildPerSample)
        if rebuild
        else mock.patch.object(trajectory_module, "ForceOptimizer", ForceOptimizer)
    )
    with patch:
        for _ in range(runs):
            with gc_paused():
                start = time.perf_counter()
                tr = solve_trajectory(t, scenario.wrench_matrices(t), scenario.wrench, scenario.limits_at())
                result.seconds.append(time.perf_counter() - start)
            if not tr.all_optimal:
                raise RuntimeError(f"{name}: some samples are not optimal")
            result.n_builds = tr.n_builds
            result.total_normal = tr.total_normal
    return result


# --------------------------------------------------------------------------- report


def machine_info() -> dict[str, Any]:
    cpu_model = ""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu_model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    try:
        usable = len(os.sched_getaffinity(0))
    except AttributeError:
        usable = os.cpu_count() or 0

    def version(name: str) -> str:
        try:
            return metadata.version(name)
        except metadata.PackageNotFoundError:
            return "not installed"

    return {
        "processor": platform.processor(),
        "machine": platform.machine(),
        "cpu_model": cpu_model,
        "cpu_count": os.cpu_count(),
        "cpus_usable": usable,
        "system": f"{platform.system()} {platform.release()}",
        "python": platform.python_version(),
        "numpy": np.__version__,
        "scipy": version("scipy"),
        "highspy": version("highspy"),
        "clarabel": version("clarabel"),
        "cvxpy": version("cvxpy"),
        "dexskill": version("dexskill"),
    }


def max_diff(a: NDArray[np.float64], b: NDArray[np.float64]) -> float:
    return float(np.max(np.abs(a - b)))


def _fmt(x: float, digits: int = 1) -> str:
    return f"{x:,.{digits}f}"


def _met(ok: bool) -> str:
    return "met" if ok else "MISSED"


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0] if __doc__ else None)
    parser.add_argument("--repeats", type=int, default=300, help="timed solves per case (default 300)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the random wrench perturbations")
    parser.add_argument("--out", type=Path, default=None, help="also write the results as JSON here")
    args = parser.parse_args(argv)
    if args.repeats < 1:
        parser.error("--repeats must be >= 1")

    started = time.perf_counter()
    contacts = sphere_contacts()
    W = wrench_matrix(contacts)
    limits = ContactLimits.from_contacts(contacts)
    layout = Layout.of(limits)
    wrenches = random_wrenches(WARMUP + args.repeats, args.seed)
    lp_solver = cvxpy_lp_solver()

    # dexskill first: its first HiGHS instance is the one whose banner is silenced.
    lp = time_calls("dexskill lp (HiGHS, hot)", dexskill_matrix_case(Method.LP, W, limits), wrenches)
    socp = time_calls(
        "dexskill socp (Clarabel, reused)", dexskill_matrix_case(Method.SOCP, W, limits), wrenches
    )
    lp_c = time_calls(
        "dexskill lp, solve(contacts, f)",
        dexskill_contacts_case(Method.LP, contacts),
        wrenches,
        "builds W and the limits from Contact values each call",
    )
    socp_c = time_calls(
        "dexskill socp, solve(contacts, f)",
        dexskill_contacts_case(Method.SOCP, contacts),
        wrenches,
        "builds W and the limits from Contact values each call",
    )
    cvx_lp = time_calls(
        f"cvxpy lp ({lp_solver}, Parameter f)", cvxpy_case(Method.LP, W, layout, lp_solver), wrenches
    )
    cvx_socp = time_calls(
        "cvxpy socp (CLARABEL, Parameter f)", cvxpy_case(Method.SOCP, W, layout, "CLARABEL"), wrenches
    )
    lin = time_calls('scipy linprog(method="highs") lp', linprog_case(W, layout), wrenches)
    traj = time_trajectory("solve_trajectory (one optimizer, updated)", False, TRAJECTORY_RUNS)
    traj_rebuild = time_trajectory("same, new ForceOptimizer per sample", True, TRAJECTORY_RUNS)
    elapsed = time.perf_counter() - started

    ratio = {
        "cvxpy_lp": cvx_lp.median_us / lp.median_us,
        "cvxpy_socp": cvx_socp.median_us / socp.median_us,
        "linprog": lin.median_us / lp.median_us,
        "trajectory_rebuild": traj_rebuild.median_s / traj.median_s,
    }
    for case, base in ((cvx_lp, lp), (cvx_socp, socp), (lin, lp)):
        case.notes = f"{case.median_us / base.median_us:.1f}x the median of {base.name}"
    lp_c.notes += f"; +{lp_c.median_us - lp.median_us:.1f} µs over solve_matrix"
    socp_c.notes += f"; +{socp_c.median_us - socp.median_us:.1f} µs over solve_matrix"
    agreement = {
        "cvxpy_lp_vs_dexskill_lp": max_diff(cvx_lp.values, lp.values),
        "cvxpy_socp_vs_dexskill_socp": max_diff(cvx_socp.values, socp.values),
        "linprog_vs_dexskill_lp": max_diff(lin.values, lp.values),
        "solve_vs_solve_matrix_lp": max_diff(lp_c.values, lp.values),
        "solve_vs_solve_matrix_socp": max_diff(socp_c.values, socp.values),
        "trajectory_rebuild_vs_updated": max_diff(traj_rebuild.total_normal, traj.total_normal),
    }
    agree = all(v <= AGREE_TOL for v in agreement.values())
    targets = {
        "lp_median_le_100us": lp.median_us <= TARGET_SOLVE_US,
        "socp_median_le_100us": socp.median_us <= TARGET_SOLVE_US,
        "lp_ge_10x_cvxpy": ratio["cvxpy_lp"] >= TARGET_VS_CVXPY,
        "socp_ge_10x_cvxpy": ratio["cvxpy_socp"] >= TARGET_VS_CVXPY,
        "trajectory_best_le_0.15s": traj.best_s <= TARGET_TRAJECTORY_S,
    }
    info = machine_info()

    out = sys.stdout.write
    out(f"# Force-solver benchmark ({dt.date.today().isoformat()})\n\n")
    out(
        f"Machine: {info['cpu_model'] or info['processor'] or 'unknown CPU'} ({info['machine']}), "
        f"{info['cpu_count']} cores ({info['cpus_usable']} usable), {info['system']}; "
        f"Python {info['python']}, numpy {info['numpy']}, scipy {info['scipy']}, "
        f"highspy {info['highspy']}, clarabel {info['clarabel']}, cvxpy {info['cvxpy']}.\n\n"
    )
    out(
        f"Problem: 4 point contacts (12 unknowns) on a sphere r = {RADIUS_M} m, mu = {MU}, "
        f"f0 = {MIN_NORMAL_N} N, 1 N weight plus N(0, {PERTURB_N} N) force noise per solve; "
        f"{WARMUP} warm-up solves, {args.repeats} timed solves per case, seed {args.seed}.\n\n"
    )
    out("| case | median [µs] | p90 [µs] | notes |\n|---|---:|---:|---|\n")
    for timing in (lp, socp, lp_c, socp_c, cvx_lp, cvx_socp, lin):
        out(f"| {timing.name} | {_fmt(timing.median_us)} | {_fmt(timing.p90_us)} | {timing.notes} |\n")
    out(
        f"\nPen trajectory, {TRAJECTORY_SAMPLES} samples over [0, {PenScenario().duration_s}] s, "
        f"W(t) + G(t) + c(t) end to end, {TRAJECTORY_RUNS} runs:\n\n"
    )
    out("| case | best [s] | median [s] | solver builds | notes |\n|---|---:|---:|---:|---|\n")
    out(f"| {traj.name} | {traj.best_s:.4f} | {traj.median_s:.4f} | {traj.n_builds} | |\n")
    out(
        f"| {traj_rebuild.name} | {traj_rebuild.best_s:.4f} | {traj_rebuild.median_s:.4f} | "
        f"{traj_rebuild.n_builds} | {ratio['trajectory_rebuild']:.1f}x the median of the updated one |\n"
    )
    out("\nAgreement (max |difference| of the optimal total normal force [N], tolerance 1e-6):\n\n")
    for key, value in agreement.items():
        out(f"- {key}: {value:.2e} ({'ok' if value <= AGREE_TOL else 'FAIL'})\n")
    out("\nTargets:\n\n")
    out(
        f"- lp median <= {TARGET_SOLVE_US:g} µs: {_fmt(lp.median_us)} µs, "
        f"{_met(targets['lp_median_le_100us'])}\n"
    )
    out(
        f"- socp median <= {TARGET_SOLVE_US:g} µs: {_fmt(socp.median_us)} µs, "
        f"{_met(targets['socp_median_le_100us'])}\n"
    )
    out(
        f"- lp >= {TARGET_VS_CVXPY:g}x faster than cvxpy: {ratio['cvxpy_lp']:.1f}x, "
        f"{_met(targets['lp_ge_10x_cvxpy'])}\n"
    )
    out(
        f"- socp >= {TARGET_VS_CVXPY:g}x faster than cvxpy: {ratio['cvxpy_socp']:.1f}x, "
        f"{_met(targets['socp_ge_10x_cvxpy'])}\n"
    )
    out(
        f"- {TRAJECTORY_SAMPLES}-sample trajectory <= {TARGET_TRAJECTORY_S:g} s: best {traj.best_s:.4f} s "
        f"(median {traj.median_s:.4f} s), {_met(targets['trajectory_best_le_0.15s'])}\n"
    )
    out(f"\nTotal benchmark time: {elapsed:.1f} s\n")

    if args.out is not None:
        document = {
            "date": dt.datetime.now(dt.UTC).isoformat(timespec="seconds"),
            "machine": info,
            "settings": {
                "repeats": args.repeats,
                "warmup": WARMUP,
                "seed": args.seed,
                "radius_m": RADIUS_M,
                "mu": MU,
                "min_normal_n": MIN_NORMAL_N,
                "perturb_sigma_n": PERTURB_N,
                "cvxpy_lp_solver": lp_solver,
                "trajectory_samples": TRAJECTORY_SAMPLES,
                "trajectory_runs": TRAJECTORY_RUNS,
            },
            "solves_us": {
                t.name: {"median": t.median_us, "p90": t.p90_us, "min": float(t.times_us.min())}
                for t in (lp, socp, lp_c, socp_c, cvx_lp, cvx_socp, lin)
            },
            "trajectory_s": {
                t.name: {"best": t.best_s, "median": t.median_s, "runs": t.seconds, "n_builds": t.n_builds}
                for t in (traj, traj_rebuild)
            },
            "ratios": ratio,
            "agreement": agreement,
            "agreement_ok": agree,
            "targets_met": targets,
            "elapsed_s": elapsed,
        }
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(document, indent=2) + "\n")
    if not agree:
        sys.stderr.write("error: the solvers disagree on the optimum (see 'Agreement')\n")
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
