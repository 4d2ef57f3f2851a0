"""Bad objects, diverging physics and stalled clocks end in the project's named errors, quickly.

Issue 13's categories as the library and the command line meet them: every
object value outside its physical bounds is a `ConfigError` at load naming the
file, the field and what is allowed; a simulation that diverges is a
`SimulationError` within seconds, its MuJoCo warnings on the ``dexskill.sim``
logger and never in ``MUJOCO_LOG.TXT``; every loop that waits on the hand's
clock also ends on a wall-clock limit.
"""

from __future__ import annotations

import logging
import math
import subprocess
import sys
import time
from importlib import import_module
from pathlib import Path
from typing import Any

import mujoco
import numpy as np
import pytest
import trimesh

from dexskill.control import TRIPOD_PRESHAPE, ForceGrasp, GraspConfig
from dexskill.control.loop_guard import LoopGuard
from dexskill.core.errors import ConfigError, SimulationError
from dexskill.experiments.inhand_rotation import RotationOptions, run_rotation
from dexskill.sim import World, WorldConfig
from dexskill.sim.divergence import LOGGER, MujocoWarningLog, route_mujoco_warnings
from dexskill.sim.objects import load_object, object_from_dict
from tests.control.stand_in import WallHand

CAN = {"name": "can", "shape": "cylinder", "radius": 0.03, "height": 0.1, "mass": 0.1}
PRISM = {"name": "jar", "shape": "prism", "radius": 0.03, "height": 0.1, "sides": 6, "mass": 0.1}


def write_toml(path: Path, table: dict[str, Any]) -> Path:
    """``table`` as TOML (numbers, strings and lists of them; floats with repr so 1e-300 survives)."""

    def value(v: Any) -> str:
        if isinstance(v, str):
            return '"' + v + '"'
        if isinstance(v, list):
            return "[" + ", ".join(value(x) for x in v) + "]"
        if isinstance(v, float) and not math.isfinite(v):
            return "nan" if math.isnan(v) else ("inf" if v > 0 else "-inf")
        return repr(v)

    path.write_text("".join(f"{k} = {value(v)}\n" for k, v in table.items()), encoding="utf-8")
    return path


# --- objects: bounds at load --------------------------------------------------------------------

BAD_OBJECTS = [
    # (what changes, the field the message names, what it says is allowed)
    ({"shape": "sphere", "radius": 35e-9, "height": None}, "radius", "allowed: 0.001 to 1 m"),
    ({"mass": 1e-300}, "mass", "allowed: 0.001 to 10 kg"),
    ({"mass": 1e20}, "mass", "allowed: 0.001 to 10 kg"),
    ({"mass": math.nan}, "mass", "allowed: 0.001 to 10 kg"),
    ({"height": math.inf}, "height", "allowed: 0.001 to 1 m"),
    ({"radius": 2.0}, "radius", "allowed: 0.001 to 1 m"),
    ({"friction": 1e300}, "friction", "allowed: 0.05 to 3"),
    ({"com_offset": [-1e200, 0.0, 1e200]}, "com_offset[0]", "must be <= 1e+06"),
    ({"com_offset": [0.0, 0.0, 0.2]}, "com_offset[2]", "allowed: -0.05 to 0.05 m (inside its bounding box)"),
    ({"shape": "box", "size": [0.05, 1e-5, 0.05], "radius": None, "height": None}, "size[1]", "0.001 to 1 m"),
    ({"name": "odd[/x][bold]"}, "name", "is not allowed: use 1-64 letters, digits"),
]


@pytest.mark.parametrize(("change", "field", "allowed"), BAD_OBJECTS)
def test_an_object_value_out_of_bounds_is_one_line_naming_file_field_and_range(
    tmp_path: Path, change: dict[str, Any], field: str, allowed: str
) -> None:
    table = {k: v for k, v in {**CAN, **change}.items() if v is not None}
    path = write_toml(tmp_path / "bad.toml", table)
    with pytest.raises(ConfigError) as info:
        load_object(path)
    message = str(info.value)
    assert message.startswith(f"{path}: {field}: "), message
    assert allowed in message and "\n" not in message


@pytest.mark.parametrize("sides", [2**40, 100_000, 65])
def test_a_prism_of_too_many_sides_is_rejected_at_once(tmp_path: Path, sides: int) -> None:
    path = write_toml(tmp_path / "jar.toml", {**PRISM, "sides": sides})
    start = time.perf_counter()
    with pytest.raises(
        ConfigError, match=rf"jar\.toml: sides: must be <= 64, got {sides}; allowed: an integer"
    ):
        load_object(path)
    assert time.perf_counter() - start < 0.5


def test_an_object_toml_that_is_not_utf8_is_a_config_error(tmp_path: Path) -> None:
    path = tmp_path / "latin1.toml"
    path.write_bytes('name = "café"\nshape = "sphere"\nradius = 0.03\nmass = 0.1\n'.encode("latin-1"))
    with pytest.raises(ConfigError, match=r"latin1\.toml: not UTF-8 text"):
        load_object(path)


@pytest.mark.parametrize("compiled", [True, False])
@pytest.mark.parametrize(
    "table",
    [
        {"name": "grain", "shape": "sphere", "radius": 1e-3, "mass": 10.0},
        {"name": "fluff", "shape": "box", "size": [0.08, 0.08, 1.0], "mass": 1e-3},
        {"name": "needle", "shape": "cylinder", "radius": 1e-3, "height": 1.0, "mass": 10.0},
        {"name": "wafer", "shape": "prism", "radius": 0.04, "height": 1e-3, "sides": 64, "mass": 1e-3},
        {
            "name": "corner",
            "shape": "box",
            "size": [0.05, 0.05, 0.1],
            "mass": 10.0,
            "com_offset": [0.025, 0.025, 0.05],
        },
    ],
)
def test_an_accepted_object_at_its_bounds_builds_and_steps(table: dict[str, Any], compiled: bool) -> None:
    """What the loader accepts MuJoCo compiles and simulates: no ValueError, no divergence."""
    world = World(object_from_dict(table), config=WorldConfig(compiled=compiled))
    world.release_object()
    world.step(200)
    assert world.time_s == pytest.approx(200 * world.control_period_s)
    assert np.all(np.isfinite(world.data.qpos)) and np.all(np.isfinite(world.data.qvel))


# --- mesh files ---------------------------------------------------------------------------------


def _mesh_table(file: str) -> dict[str, Any]:
    return {"name": "part", "shape": "mesh", "file": file, "mass": 0.1}


@pytest.mark.parametrize(
    ("name", "content", "message"),
    [
        ("noise.stl", bytes(range(256)) * 7, "could not read the mesh|expected one triangle mesh"),
        ("empty.stl", b"", "could not read the mesh|expected one triangle mesh"),
        (
            "junk.obj",
            b"v 0 0 0\nf 1 2 3\nthis is not obj\n",
            "could not read the mesh|expected one triangle mesh",
        ),
        (
            "nan.obj",
            b"v nan 0 0\nv 0.05 0 0\nv 0 0.05 0\nv 0 0 0.05\nf 1 3 2\nf 1 2 4\nf 2 3 4\nf 1 4 3\n",
            "not watertight|non-finite",
        ),
        ("part.ply", b"ply\n", r"unsupported mesh format '\.ply'; allowed: \.stl, \.obj"),
    ],
)
def test_a_bad_mesh_file_is_a_config_error_naming_it(
    tmp_path: Path, name: str, content: bytes, message: str
) -> None:
    (tmp_path / name).write_bytes(content)
    with pytest.raises(ConfigError, match=message) as info:
        object_from_dict(_mesh_table(name), base_dir=tmp_path, source="part.toml")
    assert str(info.value).startswith("part.toml: file: ") and name in str(info.value)


def test_a_huge_mesh_file_is_refused_before_it_is_read(tmp_path: Path) -> None:
    path = tmp_path / "huge.stl"
    with path.open("wb") as f:  # sparse: 17 MiB on paper, nothing on disk
        f.truncate(17 * 2**20)
    start = time.perf_counter()
    with pytest.raises(ConfigError, match=r"the file is 17\.0 MiB; allowed: up to 16 MiB"):
        object_from_dict(_mesh_table("huge.stl"), base_dir=tmp_path)
    assert time.perf_counter() - start < 0.5


def test_a_mesh_in_millimetres_names_its_size_and_the_bounds(tmp_path: Path) -> None:
    trimesh.creation.box(extents=[40.0, 50.0, 60.0]).export(tmp_path / "mm.stl")
    with pytest.raises(ConfigError, match=r"the mesh is 40 x 50 x 60 m; allowed: 0\.001 to 1 m"):
        object_from_dict(_mesh_table("mm.stl"), base_dir=tmp_path)


# --- divergence ---------------------------------------------------------------------------------


def _shoved_world(compiled: bool) -> World:
    """The bottle, let go, with a force of 1e12 N on it: MuJoCo's accelerations blow up at once."""
    world = World(load_object("bottle"), config=WorldConfig(compiled=compiled))
    world.release_object()
    world.data.xfrc_applied[world._ids.object_body, :3] = [1e12, 0.0, 0.0]
    return world


@pytest.mark.parametrize("compiled", [True, False])
def test_a_diverging_simulation_is_a_simulation_error_naming_the_object(compiled: bool) -> None:
    world = _shoved_world(compiled)
    start = time.perf_counter()
    with pytest.raises(SimulationError) as info:
        world.step(1000)
    assert time.perf_counter() - start < 5.0
    message = str(info.value)
    assert message.startswith(f"{load_object('bottle').where}: the simulation diverged at t = ")
    assert "bad qacc at DOF 16, the object's" in message and "\n" not in message
    with pytest.raises(SimulationError):  # and it stays diverged: no silent restart from MuJoCo's reset
        world.step(1)


@pytest.mark.parametrize("compiled", [True, False])
def test_time_that_does_not_advance_is_a_simulation_error(compiled: bool) -> None:
    world = World(load_object("flat-jar"), config=WorldConfig(compiled=compiled))
    world.model.opt.timestep = 0.0  # MuJoCo steps without moving its clock
    with pytest.raises(SimulationError, match=r"time went from 0 s to 0 s"):
        world.step(5)


def test_mujoco_warnings_reach_the_logger(caplog: pytest.LogCaptureFixture) -> None:
    world = _shoved_world(compiled=True)
    with caplog.at_level(logging.WARNING, logger=LOGGER.name), pytest.raises(SimulationError):
        world.step(10)
    warned = [r.getMessage() for r in caplog.records if r.name == LOGGER.name]
    assert any(m.startswith("MuJoCo: Nan, Inf or huge value in QACC at DOF 16") for m in warned), warned


def test_the_warning_log_is_rate_limited(caplog: pytest.LogCaptureFixture) -> None:
    now = [0.0]
    log = MujocoWarningLog(burst=3, window_s=10.0)
    with caplog.at_level(logging.WARNING, logger=LOGGER.name):
        monkey = pytest.MonkeyPatch()
        monkey.setattr(time, "monotonic", lambda: now[0])
        try:
            for k in range(50):
                log(f"warning {k}")
            now[0] = 11.0
            log("later")
        finally:
            monkey.undo()
    messages = [r.getMessage() for r in caplog.records if r.name == LOGGER.name]
    assert messages == [
        "MuJoCo: warning 0",
        "MuJoCo: warning 1",
        "MuJoCo: warning 2",
        "MuJoCo: 47 more warnings in the last 10 s",
        "MuJoCo: later",
    ]


DIVERGE_SCRIPT = """
import logging, sys
logging.basicConfig(stream=sys.stderr, level=logging.WARNING, format="%(name)s %(message)s")
from dexskill.core.errors import SimulationError
from dexskill.sim import World, load_object
world = World(load_object("bottle"))
world.release_object()
world.data.xfrc_applied[world._ids.object_body, :3] = [1e12, 0.0, 0.0]
try:
    world.step(3000)
except SimulationError as exc:
    print("SimulationError:", exc)
"""


def test_a_diverging_run_writes_no_mujoco_log_in_the_working_directory(tmp_path: Path) -> None:
    """A fresh interpreter, so that the handler is installed by the World itself, in an empty cwd."""
    proc = subprocess.run(
        [sys.executable, "-c", DIVERGE_SCRIPT],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr
    assert "SimulationError:" in proc.stdout and "diverged" in proc.stdout
    assert "dexskill.sim MuJoCo: Nan, Inf or huge value in QACC" in proc.stderr
    assert list(tmp_path.iterdir()) == []  # no MUJOCO_LOG.TXT, nothing else


def test_the_handler_is_process_wide_and_an_applications_own_is_kept() -> None:
    World(load_object("flat-jar"))
    ours = mujoco.get_mju_user_warning()
    assert isinstance(ours, MujocoWarningLog)
    heard: list[str] = []
    mujoco.set_mju_user_warning(heard.append)
    try:
        assert route_mujoco_warnings() is False
        world = _shoved_world(compiled=True)
        with pytest.raises(SimulationError):
            world.step(1)
        assert mujoco.get_mju_user_warning() is not ours
        assert heard and "QACC" in heard[0]
    finally:
        mujoco.set_mju_user_warning(ours)


# --- loops that wait ----------------------------------------------------------------------------


class StalledHand(WallHand):
    """A hand whose clock stopped: stepping moves nothing."""

    def step(self, n_steps: int = 1) -> None:
        pass


class SlowHand(WallHand):
    """A hand that takes 20 ms of wall-clock time per step call; nothing to touch."""

    def __init__(self) -> None:
        super().__init__(TRIPOD_PRESHAPE)
        self.walls = {}

    def step(self, n_steps: int = 1) -> None:
        time.sleep(0.02)
        super().step(n_steps)


def test_closing_on_a_hand_whose_clock_stalls_ends_at_once() -> None:
    with pytest.raises(SimulationError, match=r"the closing routine: the hand's time went from 0 s to 0 s"):
        ForceGrasp(StalledHand(TRIPOD_PRESHAPE)).close()


def test_holding_on_a_hand_whose_clock_stalls_ends_at_once() -> None:
    with pytest.raises(SimulationError, match=r"holding the grasp: the hand's time went from 0 s to 0 s"):
        ForceGrasp(StalledHand(TRIPOD_PRESHAPE)).hold(1.0)


@pytest.mark.parametrize("how", ["config", "keyword"])
def test_closing_ends_on_its_wall_clock_limit_before_its_sim_time_one(how: str) -> None:
    """4 s of sim time would take 3.2 s here; the wall limit of 0.1 s ends it after a few iterations."""
    config = GraspConfig(wall_limit_s=0.1) if how == "config" else GraspConfig()
    routine = ForceGrasp(SlowHand(), config)
    start = time.perf_counter()
    with pytest.raises(
        SimulationError, match=r"the closing routine: still running after 0\.1 s .*wall_limit_s = 0\.1 s"
    ):
        routine.close(wall_limit_s=0.1 if how == "keyword" else None)
    assert time.perf_counter() - start < 0.5
    assert 3 <= routine.iterations <= 10


def test_holding_ends_on_its_wall_clock_limit() -> None:
    routine = ForceGrasp(SlowHand())
    with pytest.raises(
        SimulationError, match=r"holding the grasp: still running after .*wall_limit_s = 0\.05 s"
    ):
        routine.hold(10.0, wall_limit_s=0.05)
    assert routine.iterations <= 6


def test_a_hold_of_a_long_time_gets_a_wall_limit_in_proportion() -> None:
    """Default: ``wall_limit_s`` per ``timeout_s`` held, here 0.05 s x (2 s / 0.5 s)."""
    routine = ForceGrasp(SlowHand(), GraspConfig(timeout_s=0.5, wall_limit_s=0.05))
    with pytest.raises(SimulationError, match=r"holding the grasp: still running .*wall_limit_s = 0\.2 s"):
        routine.hold(2.0)
    # About 10 iterations of 20 ms fit in 0.2 s; the unscaled 0.05 s would end it after at most 3.
    # A loaded host only lengthens an iteration (7 seen with another test on each core).
    assert 4 <= routine.iterations <= 14


def test_the_guard_reads_its_clock_and_names_the_hands_time() -> None:
    ticks = iter(np.arange(0.0, 1e4, 1.0))  # every reading of the clock: one more second
    guard = LoopGuard("a loop", 5.0, clock=lambda: float(next(ticks)))
    for _ in range(5):
        guard.check(0.0)  # 1 ... 5 s: within the limit
    with pytest.raises(
        SimulationError, match=r"^a loop: still running after 6\.0 s of wall-clock time, at t = 1\.500 s"
    ):
        guard.check(1.5)


@pytest.mark.parametrize("limit", [0.0, -1.0, math.nan, math.inf, 1e300])
def test_a_wall_limit_must_be_a_positive_finite_number(limit: float) -> None:
    with pytest.raises(ConfigError, match="wall_limit_s"):
        GraspConfig(wall_limit_s=limit)
    with pytest.raises(ConfigError, match="wall_limit_s"):
        RotationOptions(wall_limit_s=limit)


def test_a_rotation_run_ends_on_its_wall_clock_limit() -> None:
    start = time.perf_counter()
    with pytest.raises(
        SimulationError,
        match=r"flat-jar\.toml: the rotation run: still running after .*wall_limit_s = 0\.3 s",
    ):
        run_rotation(load_object("flat-jar"), RotationOptions(wall_limit_s=0.3, statics_floor=False))
    assert time.perf_counter() - start < 3.0


def test_a_mass_scale_beyond_the_bounds_names_the_scale() -> None:
    with pytest.raises(ConfigError, match=r"mass: must be <= 10 kg, got 15; .*mass_scale 100\)"):
        run_rotation(load_object("bottle"), RotationOptions(mass_scale=100.0))


# --- the command line ---------------------------------------------------------------------------


def cli(capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch, *args: str) -> tuple[int, str]:
    """Run ``dexskill args`` through the real entry point in-process: (exit code, stderr)."""
    cli_app = import_module("dexskill.cli.app")  # the module; the package's ``app`` is the Typer object
    monkeypatch.setattr(sys, "argv", ["dexskill", *args])
    with pytest.raises(SystemExit) as info:
        cli_app.main()
    stderr = capsys.readouterr().err
    code = info.value.code
    return (code if isinstance(code, int) else 1), stderr


def one_line(stderr: str) -> str:
    lines = [line for line in stderr.splitlines() if line.strip()]
    assert "Traceback" not in stderr
    assert len(lines) == 1, stderr
    return lines[0]


BAD_FILES: list[tuple[str, dict[str, Any] | bytes, str]] = [
    ("tiny", {**CAN, "shape": "sphere", "radius": 35e-9, "height": None}, "radius: must be >= 0.001 m"),
    ("light", {**CAN, "mass": 1e-300}, "mass: must be >= 0.001 kg"),
    ("sides", {**PRISM, "sides": 2**40}, "sides: must be <= 64"),
    ("markup", {**CAN, "name": "odd[/x][bold]"}, "name: 'odd[/x][bold]' is not allowed"),
    (
        "latin1",
        b'name = "caf\xe9"\nshape = "sphere"\nradius = 0.03\nmass = 0.1\n',
        "not UTF-8 text (byte 11 is b'\\xe9')",
    ),
]


@pytest.mark.parametrize("command", [["rotate"], ["sim", "grasp"]])
@pytest.mark.parametrize(("stem", "content", "message"), BAD_FILES)
def test_a_bad_object_file_exits_2_with_one_line_naming_file_and_field(
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    monkeypatch: pytest.MonkeyPatch,
    command: list[str],
    stem: str,
    content: dict[str, Any] | bytes,
    message: str,
) -> None:
    path = tmp_path / f"{stem}.toml"
    if isinstance(content, bytes):
        path.write_bytes(content)
    else:
        write_toml(path, {k: v for k, v in content.items() if v is not None})
    monkeypatch.chdir(tmp_path)
    start = time.perf_counter()
    code, stderr = cli(capsys, monkeypatch, *command, "--object", str(path))
    assert time.perf_counter() - start < 30.0
    assert code == 2
    line = one_line(stderr)
    assert line.startswith(f"error: {path}: ") and message in line, line  # [/x] printed as typed
    assert list(tmp_path.iterdir()) == [path]  # nothing written, no MUJOCO_LOG.TXT


def test_the_installed_entry_point_exits_2_within_30_s(tmp_path: Path) -> None:
    path = write_toml(tmp_path / "light.toml", {**CAN, "mass": 1e-300})
    proc = subprocess.run(
        [sys.executable, "-m", "dexskill", "rotate", "--object", str(path)],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=30,
        check=False,
    )
    assert proc.returncode == 2
    line = one_line(proc.stderr)
    assert line == f"error: {path}: mass: must be >= 0.001 kg, got 1e-300; allowed: 0.001 to 10 kg"


@pytest.mark.parametrize("command", [["rotate", "--no-video"], ["sim", "grasp", "--hold", "0.5"]])
def test_physics_that_diverges_mid_run_exits_2_in_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch, command: list[str]
) -> None:
    """Real MuJoCo divergence (1e12 N on the object once it is let go) through the real entry point."""
    release = World.release_object

    def release_and_shove(self: World, *args: Any, **kwargs: Any) -> Any:
        result = release(self, *args, **kwargs)
        self.data.xfrc_applied[self._ids.object_body, :3] = [1e12, 0.0, 0.0]
        return result

    monkeypatch.setattr(World, "release_object", release_and_shove)
    monkeypatch.chdir(tmp_path)
    start = time.perf_counter()
    code, stderr = cli(capsys, monkeypatch, *command, "--object", "bottle")
    assert time.perf_counter() - start < 30.0
    assert code == 2
    line = one_line(stderr)
    assert line.startswith("error: ") and "bottle" in line and "diverged" in line, line
    assert not (tmp_path / "MUJOCO_LOG.TXT").exists()
