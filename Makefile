# Two commands do all set-up on a fresh machine:
#   make demo  -> creates .venv, installs visuomotor, takes the Leaf's front-left stack apart in the simulated cell
#                 (visuomotor disassemble), prints the report path; `make bench-servo` runs the chapter-2 benchmark
#   make test  -> creates .venv, installs visuomotor with test extras, runs the test suite
PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
OUT ?= out/disassemble
DEMO_ARGS ?= --pack leaf2011 --stack front-left
SERVO_OUT ?= out/bench_servo
BENCH_ARGS ?=
export MUJOCO_GL ?= egl

.PHONY: demo bench-servo test venv clean docs results

$(BIN)/activate:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip "setuptools>=77"

$(VENV)/.installed: pyproject.toml | $(BIN)/activate
	$(BIN)/python -m pip install --quiet -e ".[test]"
	touch $@

venv: $(VENV)/.installed

demo: venv
	$(BIN)/visuomotor disassemble $(DEMO_ARGS) --out $(OUT)
	@echo "report: $(OUT)/report.html (and $(OUT)/summary.json, $(OUT)/log.jsonl)"

bench-servo: venv
	$(BIN)/visuomotor bench servo --out $(SERVO_OUT) $(BENCH_ARGS)
	@echo "report: $(SERVO_OUT)/report.html (and $(SERVO_OUT)/report.md, $(SERVO_OUT)/results.json)"

test: venv
	MPLBACKEND=Agg MUJOCO_GL=egl $(BIN)/python -m pytest -n 2 tests

clean:
	rm -rf $(VENV) out .pytest_cache .hypothesis

docs: venv
	$(BIN)/python -m mkdocs build --strict --site-dir site
	@echo "site: site/index.html"

# runs the command of every results page into out/results/<page> and rewrites docs/results/ (about 1.5 h
# on two cores; a page whose folder already holds a finished run is only re-rendered; RESULTS_ONLY=servo,cell picks)
results: venv
	$(BIN)/python -m visuomotor.bench.results_page --all --out out/results --pages docs/results $(if $(RESULTS_ONLY),--only $(RESULTS_ONLY))
