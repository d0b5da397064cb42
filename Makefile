# brickpile: two entry points. `make demo` runs the main job, `make test` the test suite.
# Both build .venv from scratch when it is missing, after tools/setup_check.py has checked Python
# >= 3.11, venv and Mesa's EGL libraries (installing them with apt-get when run as root, otherwise
# stopping with the command to run).
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
export MUJOCO_GL ?= egl
export PYOPENGL_PLATFORM ?= egl

.PHONY: demo test venv lint clean

# requirements.lock pins every package to the version the shipped results/ were made with (a fresh
# install of the pyproject ranges gets newer releases, and a newer MuJoCo builds different piles).
$(VENV)/.installed: pyproject.toml requirements.lock
	$(PYTHON) tools/setup_check.py
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	# The CPU build of torch must come first, or stable-baselines3 pulls a CUDA build.
	$(PY) -m pip install --quiet -c requirements.lock torch==2.13.0
	$(PY) -m pip install --quiet -c requirements.lock -e '.[test]'
	$(PY) -m pip check
	touch $@

venv: $(VENV)/.installed

demo: venv
	$(PY) -m experiments.demo

test: venv
	$(PY) -m pytest -q

lint: venv
	$(PY) -m ruff check .
	$(PY) -m ruff format --check .

clean:
	rm -rf $(VENV) build *.egg-info
