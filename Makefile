# All set-up happens here: a fresh machine needs only python3 (>= 3.11) with venv.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: run solve test bench clean

$(STAMP): pyproject.toml
	$(PY) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -e '.[test,plot]'
	touch $(STAMP)

# The main job: the job service on its embedded defaults (http://127.0.0.1:8000, one solver worker
# process per core, SQLite under ~/.local/share/runpredict); see the README for curl examples.
run: $(STAMP)
	$(BIN)/runpredict serve

# One solve in the foreground, no service: the paper's normal-running preset
# (exit 3 = the solver did not converge within its limits; the result is still written and marked).
solve: $(STAMP)
	$(BIN)/runpredict solve --preset paper-normal --out result-paper-normal.json

# The whole test suite (slow solver cases included).
test: $(STAMP)
	$(BIN)/python -m pytest -q

bench: $(STAMP)
	$(BIN)/python bench/bench_solver.py

clean:
	rm -rf $(VENV)
