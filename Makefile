# The two commands of the README: `make run` and `make test`.  Both create .venv on first use
# and install everything pinned in requirements.txt plus the three packages (editable).
# `make test` (the README's and CI's test command) is `make lint`, then the whole suite; any
# finding or any pytest exit code but 0 (5 included: no test collected) fails it.
# `make test-fast` is the edit loop: no DDS, no slow physics (-m "not ros and not slow").
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed
PKGS   := src/rotor_sim src/rotor_controller src/rotor_monitor
RUN_ARGS ?= --duration 10 --lockstep

.PHONY: run test test-fast bench lint presets docs clean

$(STAMP): requirements.txt $(foreach p,$(PKGS),$(p)/setup.py $(p)/package.xml)
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -r requirements.txt
	$(BIN)/python -m pip install --quiet --no-deps $(foreach p,$(PKGS),-e $(p))
	touch $(STAMP)

run: $(STAMP)
	$(BIN)/rotor-twin run $(RUN_ARGS)

test: lint
	$(BIN)/python -m pytest

test-fast: $(STAMP)
	$(BIN)/python -m pytest -m "not ros and not slow"

bench: $(STAMP)
	for b in bench/bench_*.py; do $(BIN)/python $$b || exit 1; done

lint: $(STAMP)
	$(BIN)/ruff check .

presets: $(STAMP)
	for p in $$($(BIN)/python -c "from rotor_sim.model.presets import PRESETS; print(' '.join(PRESETS))"); do \
	  $(BIN)/rotor-twin params --preset $$p --ros-params > ros_ws/config/$$p.yaml; done

docs: $(STAMP)
	$(BIN)/rotor-twin docs > docs/PARAMETERS.md

clean:
	rm -rf $(VENV) runs build install log .pytest_cache
