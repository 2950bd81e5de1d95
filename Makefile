# One-command set-up: `make demo` and `make test` install what is missing on first use.
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed-stamp

.PHONY: setup test test-all demo bench clean-venv

setup: $(STAMP)

$(STAMP): pyproject.toml tools/setup.sh
	bash tools/setup.sh
	@touch $(STAMP)

test: $(STAMP)
	$(PY) -m pytest -m "not slow" -q

test-all: $(STAMP)
	$(PY) -m pytest -q

demo: $(STAMP)
	$(VENV)/bin/capsule demo --out demo-out
	$(VENV)/bin/capsule analyze demo-out
	@echo "demo: trajectory demo-out/trajectory.h5, analysis demo-out/analysis.json, figures demo-out/figures/"

bench: $(STAMP)
	$(PY) benchmarks/bench_forces.py
	$(PY) benchmarks/bench_single_layer.py
	$(PY) benchmarks/bench_stiff.py

clean-venv:
	rm -rf $(VENV)
