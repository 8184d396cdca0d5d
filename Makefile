# Two commands do all the set-up: `make demo` and `make test`.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed
export RERUN_ANALYTICS := 0
export PYTHONDONTWRITEBYTECODE := 1

.PHONY: demo test lint bench profile eval clean fuzz screenshots

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q -e '.[test,worlds,baselines]'
	@echo "compiling the learner's kernels once (about 30 s)"
	$(PY) -c "from hsmc.core.warm import warm_kernels; warm_kernels()"
	touch $(STAMP)

demo: $(STAMP)
	$(VENV)/bin/hsmc demo

test: $(STAMP)
	$(VENV)/bin/ruff check .
	$(PY) -m pytest

fuzz: $(STAMP)  # the long fuzz run (the short one is part of make test)
	HSMC_FUZZ=long $(PY) -m pytest tests/test_fuzz.py -q

lint: $(STAMP)
	$(VENV)/bin/ruff check .

bench: $(STAMP)
	$(PY) -m benchmarks.library --long
	$(PY) -m benchmarks.routes
	$(PY) -m benchmarks.service
	$(PY) -m benchmarks.rerun_overhead

profile: $(STAMP)
	$(PY) -m benchmarks.profile_job

eval: $(STAMP)
	for s in translate5 translate-rotate-3x2 translate-continuous; do \
		$(VENV)/bin/hsmc eval --scenario $$s --seeds 0-4 --steps 60000; done
	for s in translate5 translate-rotate-3x2; do \
		$(VENV)/bin/hsmc eval --scenario $$s --seeds 0-4 --steps 60000 --sigma-m 0.25; done
	for s in translate1 translate2 translate2-far translate5-appear translate5-return; do \
		$(VENV)/bin/hsmc eval --scenario $$s --seeds 0-4 --no-baseline; done
	$(VENV)/bin/hsmc eval --scenario translate5 --steps 20000 --passes 3 --seeds 0-4 --no-baseline
	for s in arm rooms pendulum car; do \
		$(VENV)/bin/hsmc eval --scenario $$s --seeds 0-4 --baseline paper,hmm; done

recordings/demo.mcap: | $(STAMP)
	$(VENV)/bin/hsmc demo

# the README's pictures: the rerun views drawn with matplotlib from the demo's MCAP (rerun's
# viewer cannot be captured headless), and an eval plot (~40 s)
screenshots: $(STAMP) recordings/demo.mcap
	$(VENV)/bin/hsmc plot recordings/demo.mcap -o docs/img
	$(VENV)/bin/hsmc eval --scenario translate5-return --seeds 0 --no-baseline \
		--plot docs/img/eval_return.png

clean:
	rm -rf $(VENV) build *.egg-info recordings/demo.*
