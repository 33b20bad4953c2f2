# The few verbs people type. `make demo` and `make test` set everything up on a fresh machine.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
EGL_PKGS := libegl1 libegl-mesa0 libgl1-mesa-dri libopengl0
STAMP := $(VENV)/.installed
# The project's own installs take every package from requirements.lock (the engine is part of the
# physics: docs/engine.md); the wheel keeps pyproject.toml's ranges. `make lock MUJOCO=X` remakes it.
LOCK := requirements.lock
MUJOCO ?= 4.0.1
ENGINE = $(BIN)/python -c "import mujoco, numpy, scipy; print(f'engine: mujoco {mujoco.__version__}, numpy {numpy.__version__}, scipy {scipy.__version__} ($(LOCK))')"

.PHONY: setup egl demo test test-all lint bench maps lock drift clean

# A new lock or pyproject.toml gives a new venv: nothing stale stays installed. pip comes first
# (pinned), then the locked set without resolving, then the project itself without build isolation
# (setuptools from the lock), and `pip check` says whether the set is consistent.
$(STAMP): pyproject.toml $(LOCK)
	rm -rf $(VENV)
	$(PY) -m venv $(VENV)
	$(BIN)/pip install --quiet "$$(grep -E '^pip==' $(LOCK))"
	$(BIN)/pip install --quiet --no-deps -r $(LOCK)
	$(BIN)/pip install --quiet --no-deps --no-build-isolation -e .
	$(BIN)/pip check
	touch $(STAMP)

# Headless rendering needs an EGL driver: Mesa's on a CPU machine (Debian packages).
egl:
	@dpkg -s $(EGL_PKGS) >/dev/null 2>&1 || { \
	  if command -v apt-get >/dev/null 2>&1 && [ "$$(id -u)" = 0 ]; then \
	    apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq $(EGL_PKGS) >/dev/null; \
	  else echo "install the EGL packages: apt-get install $(EGL_PKGS)"; fi; }

setup: $(STAMP) egl

demo: setup
	@$(ENGINE)
	MUJOCO_GL=egl $(BIN)/stickslip demo --out stickslip-out

# The suite on every core; the 18 tests marked slow (each about 10 s or more of one core; each
# names beside its mark the test that keeps its module in `make test`) run in `make test-all`.
test: setup
	@$(ENGINE)
	MUJOCO_GL=egl $(BIN)/python -m pytest -q -n auto --dist worksteal -m "not slow"

test-all: setup
	@$(ENGINE)
	MUJOCO_GL=egl $(BIN)/python -m pytest -q -n auto --dist worksteal

lint: setup
	$(BIN)/ruff check .

bench: setup
	$(BIN)/python benchmarks/locomotion.py
	$(BIN)/python benchmarks/convergence.py
	$(BIN)/python benchmarks/overhead.py
	$(BIN)/python benchmarks/sensitivity.py
	$(BIN)/python benchmarks/reference_check.py
	$(BIN)/python benchmarks/flyback.py

# Regenerate every shipped map (after a change of the physics or of the engine, docs/engine.md):
# the inverse maps, the error maps and the whole-space maps, then the figures resting on them.
DATA := stickslip_mj/data
maps: setup
	for p in nominal as-built; do $(BIN)/stickslip calibrate --preset $$p --out $(DATA)/map_$$p.npz --nthread 2; done
	for p in nominal as-built; do $(BIN)/stickslip calibrate --space whole --preset $$p --out $(DATA)/whole_$$p.npz --nthread 2; done
	$(BIN)/stickslip errormap --preset as-built --plane xy --grid 21 --drive superpose --out build/em_ab_xy --nthread 2
	$(BIN)/stickslip errormap --preset nominal --plane xy --grid 11 --drive superpose --out build/em_n_xy --nthread 2
	$(BIN)/stickslip errormap --preset as-built --plane x-theta --grid 7 --drive superpose --out build/em_ab_xt --nthread 2
	$(BIN)/stickslip errormap --preset as-built --plane y-theta --grid 7 --drive superpose --out build/em_ab_yt --nthread 2
	cp build/em_ab_xy/errormap.npz $(DATA)/errormap_as-built_xy.npz
	cp build/em_n_xy/errormap.npz $(DATA)/errormap_nominal_xy.npz
	cp build/em_ab_xt/errormap.npz $(DATA)/errormap_as-built_x-theta.npz
	cp build/em_ab_yt/errormap.npz $(DATA)/errormap_as-built_y-theta.npz
	$(BIN)/python benchmarks/figures.py

# Remake requirements.lock from pyproject.toml with mujoco==$(MUJOCO): the newest of everything
# else that pip resolves today, in a throwaway venv. Then `make maps` and `make drift`
# (docs/engine.md, "Moving to a new engine").
lock:
	rm -rf .venv-lock
	$(PY) -m venv .venv-lock
	.venv-lock/bin/pip install --quiet --upgrade pip setuptools
	.venv-lock/bin/pip install --quiet ".[dev,cluster,rl,validate]" "mujoco==$(MUJOCO)"
	{ sed -n '1,/^[^#]/{/^#/p}' $(LOCK) | sed 's/mujoco==[0-9.]*/mujoco==$(MUJOCO)/'; \
	  .venv-lock/bin/pip freeze --all | grep -vi '^stickslip' | LC_ALL=C sort -f; } > $(LOCK).tmp
	mv $(LOCK).tmp $(LOCK)
	rm -rf .venv-lock

# The engine-drift report: the headline numbers on the locked engine and on mujoco==$(OTHER),
# each in its own venv (the other made from the lock with only the mujoco packages changed).
OTHER ?= 4.1.0
OTHER_VENV := .venv-mujoco-$(OTHER)
$(OTHER_VENV)/.installed: $(LOCK)
	rm -rf $(OTHER_VENV)
	$(PY) -m venv $(OTHER_VENV)
	$(OTHER_VENV)/bin/pip install --quiet "$$(grep -E '^pip==' $(LOCK))"
	grep -viE '^mujoco(-core|-studio|-studio-wasm)?==' $(LOCK) > $(OTHER_VENV)/lock.txt
	$(OTHER_VENV)/bin/pip install --quiet -r $(OTHER_VENV)/lock.txt "mujoco==$(OTHER)"
	$(OTHER_VENV)/bin/pip install --quiet --no-deps --no-build-isolation -e .
	touch $@

drift: setup $(OTHER_VENV)/.installed
	MUJOCO_GL=egl $(BIN)/python benchmarks/engine_drift.py --python $(BIN)/python \
	  --python $(OTHER_VENV)/bin/python $(if $(QUICK),--quick,)

clean:
	rm -rf $(VENV) .venv-mujoco-* stickslip-out .pytest_cache .ruff_cache
