# The two commands of the README. Both create .venv when it is missing and install everything.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
# The packages are the directories under src/ with a package.xml (no list to keep in step).
PACKAGES := $(patsubst %/package.xml,%,$(wildcard src/*/package.xml))
OUT ?= results/default

.PHONY: run test lint bench clean-venv

$(STAMP): requirements.txt constraints.txt $(foreach p,$(PACKAGES),$(p)/setup.py)
	test -x $(BIN)/python || $(PY) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip==26.3 setuptools==80.9.0
	$(BIN)/python -m pip install --quiet -r requirements.txt -c constraints.txt
	$(BIN)/python -m pip install --quiet --no-deps --no-build-isolation $(foreach p,$(PACKAGES),-e $(p))
	touch $(STAMP)

# Main job: the teleoperation demo on the default configuration. The delays are certified by
# teleop-lmi first, then every node runs as its own process over DDS; the run's bag, metrics
# (teleop_run.json) and figures are left in $(OUT).
run: $(STAMP)
	rm -rf $(OUT)/bag
	$(BIN)/teleop-launch --config config/teleop.yaml --bag $(OUT)/bag
	$(BIN)/teleop-report plot $(OUT)/bag --out $(OUT)

# The whole test suite, then the linters.
test: $(STAMP)
	$(BIN)/python -m pytest
	$(BIN)/ruff check .
	$(BIN)/mypy

lint: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/mypy

bench: $(STAMP)
	$(BIN)/python benchmarks/bench_sim.py

clean-venv:
	rm -rf $(VENV)
