# The few verbs people type. `make demo` and `make test` set everything up on a fresh machine.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
EGL_PKGS := libegl1 libegl-mesa0 libgl1-mesa-dri libopengl0
STAMP := $(VENV)/.installed

.PHONY: setup egl demo test lint bench maps clean

$(STAMP): pyproject.toml
	$(PY) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -e ".[dev]"
	touch $(STAMP)

# Headless rendering needs an EGL driver: Mesa's on a CPU machine (Debian packages).
egl:
	@dpkg -s $(EGL_PKGS) >/dev/null 2>&1 || { \
	  if command -v apt-get >/dev/null 2>&1 && [ "$$(id -u)" = 0 ]; then \
	    apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq $(EGL_PKGS) >/dev/null; \
	  else echo "install the EGL packages: apt-get install $(EGL_PKGS)"; fi; }

setup: $(STAMP) egl

demo: setup
	MUJOCO_GL=egl $(BIN)/stickslip demo --out stickslip-out

test: setup
	MUJOCO_GL=egl $(BIN)/python -m pytest -q

lint: setup
	$(BIN)/ruff check .

bench: setup
	$(BIN)/python benchmarks/stickslip_laws.py
	$(BIN)/python benchmarks/convergence.py
	$(BIN)/python benchmarks/overhead.py

clean:
	rm -rf $(VENV) stickslip-out .pytest_cache .ruff_cache
