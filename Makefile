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
	$(BIN)/python benchmarks/sensitivity.py
	$(BIN)/python benchmarks/reference_check.py
	$(BIN)/python benchmarks/flyback.py

# Regenerate the shipped inverse maps and error maps (after a change of the physics), ~15 min.
DATA := stickslip_mj/data
maps: setup
	for p in nominal as-built; do $(BIN)/stickslip calibrate --preset $$p --out $(DATA)/map_$$p.npz --nthread 2; done
	$(BIN)/stickslip errormap --preset as-built --plane xy --grid 21 --out build/em_ab_xy --nthread 2
	$(BIN)/stickslip errormap --preset nominal --plane xy --grid 11 --out build/em_n_xy --nthread 2
	$(BIN)/stickslip errormap --preset as-built --plane x-theta --grid 7 --out build/em_ab_xt --nthread 2
	$(BIN)/stickslip errormap --preset as-built --plane y-theta --grid 7 --out build/em_ab_yt --nthread 2
	cp build/em_ab_xy/errormap.npz $(DATA)/errormap_as-built_xy.npz
	cp build/em_n_xy/errormap.npz $(DATA)/errormap_nominal_xy.npz
	cp build/em_ab_xt/errormap.npz $(DATA)/errormap_as-built_x-theta.npz
	cp build/em_ab_yt/errormap.npz $(DATA)/errormap_as-built_y-theta.npz
	$(BIN)/python benchmarks/figures.py

clean:
	rm -rf $(VENV) stickslip-out .pytest_cache .ruff_cache
