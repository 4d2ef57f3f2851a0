"""The shipped results the regression test holds, computed by the library; run it to re-capture them.

    python -m tests.regression.capture          # rewrite tests/regression/golden.json
    python -m tests.regression.capture --check  # compare only, print the differences

Each ``*_results`` function returns plain JSON values (floats, ints, strings,
lists, dicts) in SI units unless the key names another (``_deg``, ``_mm``).
The test calls the same functions, so the recipe lives in one place; what a
refactor may change is only the import lines below, never a recipe or a number.
docs/regression.md says what is held, at which tolerance and why.
"""

from __future__ import annotations

import argparse
import fnmatch
import json
import math
import os
import platform
import subprocess
import sys
from collections.abc import Callable, Iterator
from dataclasses import asdict, dataclass
from datetime import UTC, datetime
from importlib import metadata
from pathlib import Path
from typing import Any

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np
from threadpoolctl import threadpool_info, threadpool_limits

from dexskill.devices.glove_calibration import CalibrationModel, FingerCalibration
from dexskill.devices.glove_fit import cross_validate, fit_linear, fit_network
from dexskill.devices.glove_patterns import TrainingPatterns, table1_patterns
from dexskill.experiments.glove_accuracy import user_accuracy
from dexskill.experiments.inhand_rotation import run_rotation
from dexskill.experiments.pen import PenScenario, solve_pen
from dexskill.grasp import Method, Objective, load_scenario, optimize_forces, shipped_scenarios
from dexskill.hands.human import default_user
from dexskill.sim import load_object

GOLDEN = Path(__file__).with_name("golden.json")

ROTATION_OBJECTS = ("bottle", "curvy-bottle", "flat-jar")
GLOVE_USERS = 4
"""Emulated users of bench/bench_glove.py's accuracy recipe (seeds 1000 + k, hands 0.16–0.22 m)."""


@dataclass(frozen=True)
class Tolerance:
    """A float passes when ``|got - expected| <= atol + rtol |expected|``; everything else must be equal."""

    rtol: float
    atol: float

    def __str__(self) -> str:
        return f"atol {self.atol:g} + rtol {self.rtol:g}·|expected|"


TOLERANCE = Tolerance(rtol=1e-9, atol=1e-9)
"""Every held float, on the stack it was captured on (measured bit-identical run to run there)."""

OFF_STACK_BANDS: dict[str, Tolerance | None] = {
    "table1.default_fit.cv_rmse_deg.*": Tolerance(0.0, 2.0),
    "table1.fig8_fit.training_rmse_deg*": Tolerance(0.0, 1.5),
    "table1.fig8_fit.outputs_deg*": None,
    "table1.leave_one_out.network-2-10-3.joint_rmse_deg*": Tolerance(0.0, 0.3),
    "table1.leave_one_out.network-2-10-3.tip_error_mean_m": Tolerance(0.0, 2e-4),
    "glove_users.users[[]*].alpha": None,
    "glove_users.users[[]*].network_mm": Tolerance(0.0, 1.0),
    "glove_users.users[[]*].offset_mm": Tolerance(0.0, 1.0),
    "glove_users.users[[]*].refit_mm": Tolerance(0.0, 1.0),
    "glove_users.network_mean_mm": Tolerance(0.0, 0.3),
}
"""Bands (fnmatch patterns over the held paths) for the neural-network fits that L-BFGS can end in
another local minimum of under another BLAS kernel or library version; ``None``: not held there.
They apply only when the environment differs from the capture's (`environment`); docs/regression.md
gives the spreads measured under four OpenBLAS kernels. Everything else keeps `TOLERANCE`."""


def environment() -> dict[str, Any]:
    """What the held numbers depend on besides the code: the machine, the libraries, the BLAS kernels."""
    packages = ("numpy", "scipy", "scikit-learn", "highspy", "clarabel", "mujoco", "numba")
    blas = sorted(
        f"{i['internal_api']} {i['version']} {i.get('architecture')}"
        for i in threadpool_info()
        if i.get("user_api") == "blas"
    )
    return {
        "machine": platform.machine(),
        "python": ".".join(platform.python_version_tuple()[:2]),
        "packages": {p: metadata.version(p) for p in packages},
        "blas": blas,
        "numpy_simd": numpy_simd(),
    }


def numpy_simd() -> list[str]:
    """The SIMD targets NumPy's ufuncs run on here (its dispatch picks them by CPU at import).

    The same libraries round ``exp`` and ``log`` differently under AVX-512 (``X86_V4``) than
    under AVX2 (``X86_V3``), enough to end the glove network's L-BFGS elsewhere.
    """
    from numpy.lib.introspect import opt_func_info

    return sorted({target["current"] for func in opt_func_info().values() for target in func.values()})


def tolerance_at(path: str, *, same_stack: bool) -> Tolerance | None:
    """The tolerance a held path gets; None when it is not held (a band that is ``None``, off the stack)."""
    if not same_stack:
        for pattern, band in OFF_STACK_BANDS.items():
            if fnmatch.fnmatchcase(path, pattern):
                return band
    return TOLERANCE


def _floats(values: Any) -> Any:
    """Nested lists of Python floats (NaN becomes None, which JSON can hold)."""
    array = np.asarray(values, dtype=float)
    if array.ndim > 1:
        return [_floats(row) for row in array]
    return [_number(v) for v in array.tolist()]


def _number(value: float) -> float | None:
    return float(value) if math.isfinite(value) else None


# ---------------------------------------------------------------------- the sections


def solver_results() -> dict[str, Any]:
    """Every shipped scenario × method × objective: status, objective, total normal force [N], c."""
    out: dict[str, Any] = {}
    for name in sorted(shipped_scenarios()):
        scenario = load_scenario(name)
        for method in Method:
            for objective in Objective:
                solution = optimize_forces(
                    scenario.contacts, scenario.wrench, method=method, objective=objective
                )
                out[f"{name}/{method.value}/{objective.value}"] = {
                    "status": solution.status.value,
                    "objective_value": _number(solution.objective_value),
                    "total_normal_n": _number(solution.total_normal),
                    "c": None if solution.c is None else _floats(solution.c),
                }
    return out


def pen_results() -> dict[str, Any]:
    """The default pen run (dt 10 ms, 451 samples), LP and SOCP: c(t) (T, 12) [N], total normal, status."""
    out: dict[str, Any] = {}
    for method in Method:
        trajectory = solve_pen(PenScenario(), method=method).trajectory
        out[method.value] = {
            "t_s": _floats(trajectory.t_s),
            "status": [s.value for s in trajectory.status],
            "total_normal_n": _floats(trajectory.total_normal),
            "c_n": _floats(trajectory.c),
        }
    return out


def _network_fit(calibration: FingerCalibration, patterns: TrainingPatterns) -> dict[str, Any]:
    return {
        "alpha": calibration.alpha,
        "converged": calibration.converged,
        "cv_rmse_deg": {f"{a:g}": float(np.rad2deg(v)) for a, v in calibration.cv_rmse_rad.items()},
        "training_rmse_deg": _floats(np.rad2deg(calibration.training_rmse_rad)),
        "outputs_deg": _floats(np.rad2deg(calibration.apply(patterns.psi_rad))),
    }


def table1_results() -> dict[str, Any]:
    """Table 1 [deg, m]: the default fit (seed 0, α by 5-fold CV), fig. 8's fit (α = 1e-4), and
    ``dexskill glove compare``'s leave-one-out table (network, linear, affine)."""
    patterns = table1_patterns()
    chain = default_user().chain(patterns.finger)
    compare = {}
    for model in CalibrationModel:
        cv = cross_validate(patterns, model)
        tip_m = cv.tip_error_m(chain)
        compare[model.value] = {
            "alpha": cv.alpha,
            "joint_rmse_deg": _floats(np.rad2deg(cv.joint_rmse_rad)),
            "tip_error_mean_m": float(tip_m.mean()),
            "tip_error_max_m": float(tip_m.max()),
        }
    return {
        "default_fit": _network_fit(fit_network(patterns), patterns),
        "fig8_fit": _network_fit(fit_network(patterns, alpha=1e-4), patterns),
        "affine_training_rmse_deg": _floats(np.rad2deg(fit_linear(patterns, offset=True).training_rmse_rad)),
        "leave_one_out": compare,
    }


def glove_user_results() -> dict[str, Any]:
    """bench/bench_glove.py's accuracy recipe on `GLOVE_USERS` users: mean held-out tip errors [mm]."""
    users = [asdict(user_accuracy(k, GLOVE_USERS)) for k in range(GLOVE_USERS)]
    return {
        "users": users,
        "network_mean_mm": float(np.mean([u["network_mm"] for u in users])),
        "affine_mean_mm": float(np.mean([u["affine_mm"] for u in users])),
    }


def _ended_by(reason: str) -> str:
    """The kind of end (``sensor edge``, ``weak grip``, ...), not the wording of its detail."""
    return reason.split(" (", 1)[0]


def rotation_results() -> dict[str, Any]:
    """``run_rotation(load_object(name)).metrics()`` for the shipped objects, default protocol."""
    out: dict[str, Any] = {}
    for name in ROTATION_OBJECTS:
        metrics = run_rotation(load_object(name)).metrics()
        held = {
            key: value
            for key, value in metrics.items()
            if key not in ("object", "phases", "message", "force_floor_n")
        }
        held["message"] = metrics["message"]
        held["phases"] = [
            {
                "direction": p["direction"],
                "iterations": p["iterations"],
                "rotation_deg": p["rotation_deg"],
                "estimated_rotation_deg": p["estimated_rotation_deg"],
                "ended_by": _ended_by(p["ended_by"]),
            }
            for p in metrics["phases"]
        ]
        held["force_floor_n"] = metrics["force_floor_n"]
        out[name] = _plain(held)
    return out


def _plain(value: Any) -> Any:
    """JSON values: NaN as None, numpy scalars as Python ones."""
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_plain(v) for v in value]
    if isinstance(value, bool | np.bool_):
        return bool(value)
    if isinstance(value, int | np.integer):
        return int(value)
    if isinstance(value, float | np.floating):
        return _number(float(value))
    return value


SECTIONS: dict[str, Callable[[], dict[str, Any]]] = {
    "solver": solver_results,
    "pen": pen_results,
    "table1": table1_results,
    "glove_users": glove_user_results,
    "rotation": rotation_results,
}


def compute(section: str) -> dict[str, Any]:
    """One section's values, with BLAS held to one thread so that the thread count cannot matter."""
    with threadpool_limits(limits=1):
        return _plain(SECTIONS[section]())


# ---------------------------------------------------------------------- comparing


def _leaves(value: Any, path: str) -> Iterator[tuple[str, Any]]:
    if isinstance(value, dict):
        for key, item in value.items():
            yield from _leaves(item, f"{path}.{key}")
    elif isinstance(value, list):
        yield f"{path}.len", len(value)
        for i, item in enumerate(value):
            yield from _leaves(item, f"{path}[{i}]")
    else:
        yield path, value


def differences(expected: Any, got: Any, path: str, *, same_stack: bool = True) -> list[str]:
    """One line per held quantity that changed: which, expected, got, and the tolerance it broke.

    Keys that ``got`` has and ``expected`` lacks are new results, not changes, and pass.
    """
    current = dict(_leaves(got, path))
    lines = []
    for where, want in _leaves(expected, path):
        tolerance = tolerance_at(where, same_stack=same_stack)
        if tolerance is None:
            continue
        if where not in current:
            lines.append(f"{where}: missing (expected {want!r})")
            continue
        have = current[where]
        is_float = isinstance(want, float) and isinstance(have, int | float) and not isinstance(have, bool)
        if is_float:
            bound = tolerance.atol + tolerance.rtol * abs(want)
            if not abs(have - want) <= bound:
                lines.append(
                    f"{where}: expected {want!r}, got {have!r} "
                    f"(|diff| {abs(have - want):.3g} > {bound:.3g} = {tolerance})"
                )
        elif want != have or type(want) is not type(have):
            lines.append(f"{where}: expected {want!r}, got {have!r} (must be equal)")
    return lines


# ---------------------------------------------------------------------- capturing


def _header() -> dict[str, Any]:
    root = Path(__file__).resolve().parents[2]

    def git(*args: str) -> str:
        return subprocess.run(
            ["git", *args], cwd=root, capture_output=True, text=True, check=True
        ).stdout.strip()

    return {
        "commit": git("rev-parse", "HEAD"),
        # Files under src/ that differed from the commit when the numbers were taken (none, ideally).
        "src_modified_at_capture": git("diff", "--name-only", "HEAD", "--", "src").split(),
        "captured_utc": datetime.now(UTC).strftime("%Y-%m-%dT%H:%M:%SZ"),
        "environment": environment(),
        "recapture": "python -m tests.regression.capture (docs/regression.md says when)",
    }


def _dump(value: Any, indent: str = "") -> str:
    """JSON with one line per list of numbers (a row of c(t)), so that a re-capture diffs by row."""
    inner = indent + " "
    if isinstance(value, dict) and value:
        items = [f"{inner}{json.dumps(k)}: {_dump(v, inner)}" for k, v in value.items()]
        return "{\n" + ",\n".join(items) + "\n" + indent + "}"
    if isinstance(value, list) and any(isinstance(v, dict | list) for v in value):
        return "[\n" + ",\n".join(inner + _dump(v, inner) for v in value) + "\n" + indent + "]"
    return json.dumps(value, allow_nan=False)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="compare with golden.json, write nothing")
    parser.add_argument("--section", choices=sorted(SECTIONS), action="append", help="only these")
    args = parser.parse_args()
    names = args.section or list(SECTIONS)
    if args.check:
        golden = json.loads(GOLDEN.read_text())
        same = golden["header"]["environment"] == environment()
        print("stack: the capture's (all at the tolerance)" if same else "stack: another (bands apply)")
        failed = 0
        for name in names:
            lines = differences(golden["sections"][name], compute(name), name, same_stack=same)
            print(f"{name}: {'ok' if not lines else f'{len(lines)} differences'}")
            for line in lines[:40]:
                print(f"  {line}")
            failed += bool(lines)
        return 1 if failed else 0
    previous = json.loads(GOLDEN.read_text())["sections"] if GOLDEN.exists() and args.section else {}
    sections = {**previous, **{name: compute(name) for name in names}}
    document = {
        "header": _header(),
        "tolerance": {"rtol": TOLERANCE.rtol, "atol": TOLERANCE.atol},
        "off_stack_bands": {
            k: None if v is None else {"rtol": v.rtol, "atol": v.atol} for k, v in OFF_STACK_BANDS.items()
        },
        "sections": {name: sections[name] for name in SECTIONS if name in sections},
    }
    GOLDEN.write_text(_dump(document) + "\n")
    print(f"wrote {GOLDEN} at {document['header']['commit']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
