# The README's two commands. Both create .venv when it is missing.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
DEV_STAMP := $(VENV)/.installed-dev

.PHONY: demo test lint typecheck bench clean sysdeps

# Offscreen rendering (MuJoCo on EGL) needs Mesa's EGL; installed with apt when we are root
# and the libraries are missing, and skipped quietly elsewhere.
EGL_PACKAGES := libegl1 libegl-mesa0 libgl1-mesa-dri libgles2

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip

$(STAMP): pyproject.toml | $(BIN)/python
	$(BIN)/pip install --quiet -e .
	touch $@

$(DEV_STAMP): pyproject.toml | $(BIN)/python
	$(BIN)/pip install --quiet -e '.[dev]'
	touch $@ $(STAMP)

# The main job: seed 001's in-hand rotation of the regular bottle, with plots, video and metrics.
demo: sysdeps $(STAMP)
	mkdir -p out
	MUJOCO_GL=egl $(BIN)/dexskill rotate --object bottle --out out --json > out/summary.json
	@echo "wrote out/joints.png, out/forces.png, out/rotation.png, out/video.mp4, out/metrics.json, out/recording.h5"

sysdeps:
	@if [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null && ! ldconfig -p | grep -q libEGL_mesa; then \
		apt-get update -qq && apt-get install -y -qq --no-install-recommends $(EGL_PACKAGES); fi

lint: $(DEV_STAMP)
	$(BIN)/ruff check src tests bench examples
	$(BIN)/ruff format --check src tests bench examples

typecheck: $(DEV_STAMP)
	$(BIN)/mypy

test: sysdeps lint typecheck
	MUJOCO_GL=egl $(BIN)/pytest

bench: $(DEV_STAMP)
	$(BIN)/python bench/bench_force_solvers.py
	MUJOCO_GL=egl $(BIN)/python bench/bench_world.py
	MUJOCO_GL=egl $(BIN)/python bench/bench_rotation.py
	MUJOCO_GL=egl $(BIN)/python bench/bench_glove.py

clean:
	rm -rf $(VENV) out .pytest_cache .mypy_cache .ruff_cache
