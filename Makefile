# All set-up happens here: a fresh machine needs only python3 (>= 3.11) with venv.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: run test bench clean

$(STAMP): pyproject.toml
	$(PY) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -e '.[test,plot]'
	touch $(STAMP)

# The main job (for now): solve the paper's normal-running preset and print its summary
# (exit 3 = the solver did not converge within its limits; the result is still written and marked).
run: $(STAMP)
	$(BIN)/runpredict solve --preset paper-normal --hessian limited-memory --max-iter 3000 \
		--out result-paper-normal.json

# The whole test suite (slow solver cases included).
test: $(STAMP)
	$(BIN)/python -m pytest -q

bench: $(STAMP)
	$(BIN)/python bench/bench_solver.py

clean:
	rm -rf $(VENV)
