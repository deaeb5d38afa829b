# COCrIP-cosim. Every target works from a fresh clone: `setup` builds .venv from the
# pinned requirements, the others depend on it.
PYTHON   ?= python3
VENV     := .venv
PY       := $(VENV)/bin/python
STAMP    := $(VENV)/.installed
COMPILER ?= pymoca
WORKERS  ?= $(shell nproc 2>/dev/null || echo 1)
# where cosim, tune, elbow-map and replay write (make clean removes ./results only)
RESULTS  ?= results

.PHONY: setup lock fmus test test-fast lint cosim design-reports reproduce bench tune elbow-map replay clean

setup: $(STAMP)

$(STAMP): requirements.txt pyproject.toml
	@echo "setup 1/3: the virtual environment $(VENV)"
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade "pip>=23"
	@echo "setup 2/3: $$(grep -c '==' requirements.txt) pinned packages from requirements.txt (a few minutes the first time)"
	$(PY) -m pip install --progress-bar off -r requirements.txt
	@echo "setup 3/3: this project, editable, and its bytecode (PYTHONDONTWRITEBYTECODE leaves Python none)"
	$(PY) -m pip install --quiet --no-deps --no-build-isolation -e .
	$(PY) -m compileall -q cosim can_bus fmus
	touch $(STAMP)

# requirements.txt, the lock: every package pinned, resolved from pyproject.toml's
# dependencies with pip-tools (pins already there are kept; LOCK_FLAGS=--upgrade moves them)
lock:
	$(PYTHON) -m venv $(VENV)-lock
	$(VENV)-lock/bin/pip install --quiet pip-tools==7.7.0
	$(VENV)-lock/bin/pip-compile --quiet --no-header --no-annotate --no-emit-find-links --allow-unsafe \
		--strip-extras --extra dev $(LOCK_FLAGS) --output-file requirements.txt pyproject.toml

# Builds every actuator FMU into fmus/build/; rebuilds only those whose sources changed.
fmus: $(STAMP)
	$(PY) -m fmus build-all --compiler $(COMPILER)

test: $(STAMP) fmus
	$(PY) -m pytest -q

# The edit loop: every test but those marked slow (4 s or more each)
test-fast: $(STAMP) fmus
	$(PY) -m pytest -q -m "not slow"

# ruff (pycodestyle, pyflakes, bugbear, import order, pyupgrade) and mypy on the packages,
# as configured in pyproject.toml
lint: $(STAMP)
	$(PY) -m ruff check cosim can_bus fmus tests
	$(PY) -m mypy

# The quasi-static spring design of the paper (and with equal traction sharing, which the
# scenarios' springs use) into $(RESULTS)/design/; their LPs are cached by input hash.
DESIGN_REPORTS = mkdir -p $(RESULTS)/design && \
	$(PY) -m cosim design vertical --pipe-diameter 0.075 --mu 0.5 --sharing optimal > $(RESULTS)/design/vertical_optimal.txt && \
	$(PY) -m cosim design vertical --pipe-diameter 0.075 --mu 0.5 > $(RESULTS)/design/vertical_equal.txt && \
	$(PY) -m cosim design mu-lim --pipe-diameter 0.075 --mu 0.5 > $(RESULTS)/design/mu_lim.txt && \
	$(PY) -m cosim design bend --pipe-diameter 0.075 --inner-wall-radius 0.06 --steps 360 \
		--plot $(RESULTS)/design/bend_stiffness.png --rc-sweep --rc-plot $(RESULTS)/design/bend_rc_sensitivity.png \
		> $(RESULTS)/design/bend.txt

design-reports: $(STAMP)
	$(DESIGN_REPORTS)

# The main job: every co-simulation scenario into $(RESULTS)/<scenario>/ with a summary
# table of the checks (their plots drawn after it), and beside them the design reports,
# whose summary ends the output.
cosim: $(STAMP) fmus
	$(PY) -m compileall -q cosim can_bus fmus
	mkdir -p $(RESULTS)/design
	@echo "the quasi-static design reports run beside the scenarios, into $(RESULTS)/design/"
	@( $(DESIGN_REPORTS) ) > $(RESULTS)/design/log.txt 2>&1 & reports=$$!; \
	$(PY) -m cosim run --all --keep-going --workers $(WORKERS) --out $(RESULTS); runs=$$?; \
	if ! wait $$reports; then cat $(RESULTS)/design/log.txt; echo "error: the design reports failed"; exit 1; fi; \
	echo; echo "quasi-static design:"; \
	grep -h -E '^(Straight-pipe|objective|mu_lim \(|Circular-pipe|selected springs)' $(RESULTS)/design/vertical_optimal.txt \
		$(RESULTS)/design/vertical_equal.txt $(RESULTS)/design/mu_lim.txt $(RESULTS)/design/bend.txt; \
	echo "(the quasi-static design's full output: $(RESULTS)/design/*.txt)"; exit $$runs

# Paper reproduction report (quasi-static design, paper Sections IV-V).
reproduce: $(STAMP)
	$(PY) -m cosim design report --out docs/paper-reproduction.md

# Benchmarks: every speed figure measured in one run (scenario real-time factors with and
# without CAN, master overhead per FMU-step beside a plain FMPy loop, the contact model,
# scaling, FMU build time, sweep throughput, libcosim beside our master on the same FMUs, whole
# `cosim run` and `make cosim` processes) into results/bench.json and docs/benchmarks.md.
bench: $(STAMP) fmus
	$(PY) -m pip install --quiet -r requirements-bench.txt
	$(PY) -m cosim.bench

# Tuning: the actuators' loops linearized (margins, bandwidth, step response, requirements
# from the design) into results/tuning/, then the shipped small gain sweep (72
# co-simulations in parallel worker processes) into results/sweep_small/ with its plots.
tune: $(STAMP) fmus
	$(PY) -m cosim tune loops --out $(RESULTS)/tuning
	$(PY) -m cosim sweep small --out $(RESULTS)/sweep_small

# Elbow map: the dynamic co-simulation against the quasi-static elbow passage, 16 points
# (Rc x spring ratio x mu, both directions) in parallel workers into results/elbow_map/;
# drop --quick for the 240-point map.
elbow-map: $(STAMP) fmus
	$(PY) -m cosim elbow-map --quick --out $(RESULTS)/elbow_map/elbow_map_quick

# Replays the shipped CAN log of the horizontal scenario against the model and reports
# where the drives' recorded feedback and the model's differ (bit for bit here).
replay: $(STAMP) fmus
	$(PY) -m cosim replay can_bus/examples/horizontal_0p5s.log --scenario horizontal --out $(RESULTS)/replay

clean:
	rm -rf fmus/build results .pytest_cache
