# COCrIP-cosim. Every target works from a fresh clone: `setup` builds .venv from the
# pinned requirements, the others depend on it.
PYTHON   ?= python3
VENV     := .venv
PY       := $(VENV)/bin/python
STAMP    := $(VENV)/.installed
COMPILER ?= pymoca

.PHONY: setup fmus test cosim reproduce bench clean

setup: $(STAMP)

$(STAMP): requirements.txt pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade "pip>=23"
	$(PY) -m pip install --quiet -r requirements.txt
	$(PY) -m pip install --quiet --no-deps --no-build-isolation -e .
	touch $(STAMP)

# Builds every actuator FMU into fmus/build/; rebuilds only those whose sources changed.
fmus: $(STAMP)
	$(PY) -m fmus build-all --compiler $(COMPILER)

test: $(STAMP) fmus
	$(PY) -m pytest -q

# Paper reproduction report (quasi-static design, paper Sections IV-V).
reproduce: $(STAMP)
	$(PY) -m cosim design report --out docs/paper-reproduction.md

clean:
	rm -rf fmus/build results .pytest_cache
