# Two commands do all set-up on a fresh machine:
#   make demo  -> creates .venv, installs visuomotor, runs the chapter-2 servo benchmark, prints the report path
#   make test  -> creates .venv, installs visuomotor with test extras, runs the test suite
PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
OUT ?= out/bench_servo
BENCH_ARGS ?=
export MUJOCO_GL ?= egl

.PHONY: demo test venv clean

$(BIN)/activate:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip

$(VENV)/.installed: pyproject.toml | $(BIN)/activate
	$(BIN)/python -m pip install --quiet -e ".[test]"
	touch $@

venv: $(VENV)/.installed

demo: venv
	$(BIN)/visuomotor bench servo --out $(OUT) $(BENCH_ARGS)
	@echo "report: $(OUT)/report.html (and $(OUT)/report.md, $(OUT)/results.json)"

test: venv
	MPLBACKEND=Agg MUJOCO_GL=egl $(BIN)/python -m pytest -n 2 tests

clean:
	rm -rf $(VENV) out .pytest_cache .hypothesis
