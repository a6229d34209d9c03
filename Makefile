# planar2r: `make benchmark` and `make test` set up everything they need on first use.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
EDITABLE := $(VENV)/.editable

# Mesa renders MuJoCo offscreen on the CPU (EGL first, OSMesa as the fallback); the AVR
# toolchain builds the firmware and simavr runs it; Xvfb gives the viewer test a display.
DEBIAN_PACKAGES := libegl1 libegl-mesa0 libgl1-mesa-dri libosmesa6 \
	gcc libc6-dev pkg-config gcc-avr binutils-avr avr-libc arduino-core-avr simavr libsimavr-dev \
	libelf-dev xvfb xauth avrdude chromium-headless-shell

# The paper's trajectories: make benchmark runs the firmware twin on these (each takes its
# motion time in the simulator); make twin runs it on every planner's trajectory.
PAPER_TRAJECTORIES := $(foreach c,case1 case2,$(foreach p,bezier nurbs nurbs_uniform,results/$(c)_$(p).npz))

.DEFAULT_GOAL := help
.PHONY: help setup system-packages firmware benchmark test check format clean flash

help:  ## list the targets
	@grep -E '^[a-z-]+:.*## ' $(MAKEFILE_LIST) | awk -F':.*## ' '{printf "  make %-10s %s\n", $$1, $$2}'

$(STAMP): requirements.lock requirements-nodeps.lock
	@$(PYTHON) -c 'import sys; sys.exit(sys.version_info < (3, 11))' || \
		{ echo "error: planar2r needs Python 3.11 or newer ($(PYTHON) is $$($(PYTHON) --version))"; exit 1; }
	@$(PYTHON) -c 'import ensurepip, venv' 2>/dev/null || tools/ensure-debian-packages python3-venv
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --disable-pip-version-check -r requirements.lock
	$(BIN)/python -m pip install --quiet --disable-pip-version-check --no-deps -r requirements-nodeps.lock
	@touch $(STAMP)

# planar2r itself in .venv, editable: `.venv/bin/dask scheduler` and `dask worker` then import
# it as they are, from any folder (docs/SWEEPS.md).
$(EDITABLE): $(STAMP) pyproject.toml
	$(BIN)/python -m pip install --quiet --disable-pip-version-check --no-deps -e .
	@touch $(EDITABLE)

setup: $(EDITABLE)  ## create .venv with the pinned packages

system-packages:  ## install the Debian packages the renderer needs, when missing
	@tools/ensure-debian-packages $(DEBIAN_PACKAGES)

firmware: $(EDITABLE) system-packages  ## build the firmware and the simulator; print flash and RAM use
	$(BIN)/python -m hw.build

flash: firmware  ## upload the firmware to an UNO through its bootloader, check it (PORT=...)
	$(BIN)/python -m hw.flash $(if $(PORT),--port $(PORT))

benchmark: firmware  ## plan and replay every case: Table 3, the planner table, figures, videos
	MPLBACKEND=Agg $(BIN)/python -m harness benchmark --out results
	MPLBACKEND=Agg $(BIN)/python -m harness planners --out results --quiet --jobs 2
	rm -rf results/sweeps/default
	$(BIN)/python -m harness sweep suites/default.toml --out results/sweeps/default --quiet
	MPLBACKEND=Agg $(BIN)/python -m harness report results/sweeps/default --out results/sweep \
		--screenshots --readme README.md
	$(BIN)/python -m harness ompl-log results/sweeps/default --out results/sweeps/default/ompl \
		--db results/sweep/planner_arena.db
	$(BIN)/python -m hw.stress --out results/hw_stress.md
	$(BIN)/python -m hw.stress --fuzz 10100000
	MPLBACKEND=Agg $(BIN)/python -m hw.twin $(PAPER_TRAJECTORIES) --out results/twin.md
	@mkdir -p .benchmarks
	$(BIN)/python -m pytest benchmarks --benchmark-enable --benchmark-only \
		--benchmark-columns=min,median,iqr,max,rounds --benchmark-sort=name \
		--benchmark-json=.benchmarks/speed.json -p no:cacheprovider -q
	@# The sweep report's reference check, again at the very end (issue 14).
	@echo  # OMPL's bindings end their leak report without a newline
	@grep -m1 '^reference planning time:' results/sweep/reference_check.md
	@grep -m1 '^reference check:' results/sweep/reference_check.md | \
		sed 's|)$$|; results/sweep/reference_check.md)|'

.PHONY: twin
twin: firmware  ## the firmware's pulses move the MuJoCo arm, for every planner's trajectory in results/
	MPLBACKEND=Agg $(BIN)/python -m hw.twin $(filter-out %_workspace.npz,$(wildcard results/case*_*.npz)) --out results/twin_all.md

.PHONY: sweep
sweep: $(EDITABLE)  ## every planner over the large generated suite on Dask (resumes if cut), report in results/sweep_large
	$(BIN)/python -m harness sweep suites/large.toml --out results/sweeps/large --resume
	MPLBACKEND=Agg $(BIN)/python -m harness report results/sweeps/large --out results/sweep_large

.PHONY: sweep-reference
sweep-reference: $(EDITABLE)  ## the reference checked on 1,400 generated scenes (resumes if cut), report in results/sweep_reference
	$(BIN)/python -m harness sweep suites/reference.toml --out results/sweeps/reference --resume
	MPLBACKEND=Agg $(BIN)/python -m harness report results/sweeps/reference --out results/sweep_reference

# The suite runs on TEST_WORKERS pytest-xdist workers (CI has 2 cores). With --dist loadgroup
# the simulated boards' tests (tests/hw/conftest.py) run one at a time on one worker, and the
# other workers, which take the rest, yield the CPU to it (tests/conftest.py). The 15 slowest
# tests are listed at the end. Three workers on two cores: the simulated boards' worker mostly
# waits on the simulator's clock, so two CPU-bound workers share what it leaves. In a clean
# clone on this 2-core machine (2026-12-17): 1,089 tests in 283 s, the whole target 6 min 49 s
# with the .venv's set-up.
TEST_WORKERS ?= 3

test: firmware  ## lint, type-check and run the test suite on parallel workers; the slowest last
	$(BIN)/ruff check .
	$(BIN)/mypy
	@# numba's disk cache, filled once here (cold, about 15 s): else each worker compiles the same
	$(BIN)/python -c "from planners.warmup import warm_kernels; warm_kernels()"
	MPLBACKEND=Agg $(BIN)/python -m pytest -q -n $(TEST_WORKERS) --dist loadgroup --durations=15

check: $(EDITABLE)  ## lint, format check and type check
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .
	$(BIN)/mypy

format: $(EDITABLE)  ## apply ruff's fixes and formatting
	$(BIN)/ruff check --fix .
	$(BIN)/ruff format .

clean:  ## remove the virtual environment and caches (results/ stays)
	rm -rf $(VENV) .pytest_cache .mypy_cache .ruff_cache .benchmarks build
