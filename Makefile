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
	$(VENV)/bin/capsule demo

bench: $(STAMP)
	$(PY) benchmarks/bench_forces.py

clean-venv:
	rm -rf $(VENV)
