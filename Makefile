# The README's two commands. Both create .venv when it is missing.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
DEV_STAMP := $(VENV)/.installed-dev
BENCH_STAMP := $(VENV)/.installed-bench
# make bench's exact versions: the dev lock plus the bench extra (torch and the rest); make test never reads it.
BENCH_LOCK := requirements/bench-lock.txt
# Every dependency's exact version; pyproject keeps the lower bounds for library users.
LOCK := requirements/lock.txt
PIP_VERSION := 26.3.1
# CI starts from a fresh venv and must not reuse a wheel cache that another run left behind.
PIP_INSTALL := $(BIN)/pip install --quiet $(if $(CI),--no-cache-dir,) -c $(LOCK)
# How many generated inputs `make fuzz` feeds every loader (the suite's bounded run uses far fewer).
FUZZ_EXAMPLES ?= 10000

.PHONY: demo test lint typecheck bench clean sysdeps fuzz lock docs

# Offscreen rendering (MuJoCo on EGL) needs Mesa's EGL; installed with apt when we are root
# and the libraries are missing, and skipped quietly elsewhere.
EGL_PACKAGES := libegl1 libegl-mesa0 libgl1-mesa-dri libgles2

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet $(if $(CI),--no-cache-dir,) pip==$(PIP_VERSION)

$(STAMP): pyproject.toml $(LOCK) | $(BIN)/python
	$(PIP_INSTALL) -e .
	touch $@

$(DEV_STAMP): pyproject.toml $(LOCK) | $(BIN)/python
	$(PIP_INSTALL) -e '.[dev]'
	touch $@ $(STAMP)

$(BENCH_STAMP): pyproject.toml $(BENCH_LOCK) | $(BIN)/python
	$(BIN)/pip install --quiet $(if $(CI),--no-cache-dir,) -c $(BENCH_LOCK) -e '.[dev,bench]'
	touch $@ $(DEV_STAMP) $(STAMP)

# The main job: seed 001's in-hand rotation of the regular bottle, with plots, video and metrics.
demo: sysdeps $(STAMP)
	mkdir -p out
	MUJOCO_GL=egl $(BIN)/dexskill rotate --object bottle --out out --overwrite --json > out/summary.json
	@echo "wrote out/joints.png, out/forces.png, out/rotation.png, out/video.mp4, out/metrics.json, out/recording.h5"

# The viewer's browser tests drive Debian's chromium (Playwright's own browser download is not used).
sysdeps:
	@if [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null && ! ldconfig -p | grep -q libEGL_mesa; then \
		apt-get update -qq && apt-get install -y -qq --no-install-recommends $(EGL_PACKAGES); fi
	@if [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null && ! command -v chromium >/dev/null; then \
		apt-get update -qq && apt-get install -y -qq --no-install-recommends chromium; fi

lint: $(DEV_STAMP)
	$(BIN)/ruff check src tests bench examples tools
	$(BIN)/ruff format --check src tests bench examples tools

typecheck: $(DEV_STAMP)
	$(BIN)/mypy

# The suite runs one worker per core (CI's 2 cores halve its time); a test file stays on one worker,
# so its module fixtures are built once. TEST_WORKERS=0 runs it in this process.
TEST_WORKERS ?= auto
test: sysdeps lint typecheck
	MUJOCO_GL=egl $(BIN)/pytest -n $(TEST_WORKERS) --dist loadfile

bench: $(BENCH_STAMP)
	$(BIN)/python bench/bench_force_solvers.py
	MUJOCO_GL=egl $(BIN)/python bench/bench_world.py
	MUJOCO_GL=egl $(BIN)/python bench/bench_rotation.py
	MUJOCO_GL=egl $(BIN)/python bench/bench_glove.py
	MUJOCO_GL=egl $(BIN)/python bench/bench_planner.py
	$(BIN)/python bench/bench_skill_store.py
	MUJOCO_GL=egl $(BIN)/python bench/bench_skill_extract.py
	$(BIN)/python bench/bench_retarget.py
	MUJOCO_GL=egl $(BIN)/python bench/bench_transfer.py
	$(BIN)/python bench/bench_recognise.py
	MUJOCO_GL=egl $(BIN)/python bench/bench_viewer.py
	MUJOCO_GL=egl $(BIN)/python bench/bench_sweep.py
	MUJOCO_GL=egl $(BIN)/python bench/bench_can_loop.py

# The guides and the API reference (from the docstrings) as HTML in out/docs-site; any warning fails.
docs: $(DEV_STAMP)
	NO_MKDOCS_2_WARNING=1 $(BIN)/mkdocs build --strict
	@echo "wrote out/docs-site/index.html"

# The long fuzz run: FUZZ_EXAMPLES generated inputs per loader, counts written to out/fuzz.json.
fuzz: $(DEV_STAMP)
	mkdir -p out
	DEXSKILL_HYPOTHESIS=explore DEXSKILL_FUZZ_EXAMPLES=$(FUZZ_EXAMPLES) DEXSKILL_FUZZ_REPORT=out/fuzz.json \
		MUJOCO_GL=egl $(BIN)/pytest -m fuzz -q

# Re-resolve every dependency at its newest allowed version and pin the result.
lock: | $(BIN)/python
	rm -rf .venv-lock
	$(PYTHON) -m venv .venv-lock
	.venv-lock/bin/pip install --quiet --upgrade pip
	.venv-lock/bin/pip install --quiet -e '.[dev]'
	{ head -3 $(LOCK); .venv-lock/bin/pip freeze --exclude-editable; } > $(LOCK).new
	mv $(LOCK).new $(LOCK)
	rm -rf .venv-lock

clean:
	rm -rf $(VENV) out .pytest_cache .mypy_cache .ruff_cache
