# NDI Studio. `make demo` sets everything up and runs the main job on a sample part;
# `make test` sets up and runs the test suite.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
OUT ?= out/demo

.PHONY: setup demo test bench bench-coverage clean

setup: $(STAMP)

$(STAMP): setup.cfg pyproject.toml scripts/setup-system.sh
	bash scripts/setup-system.sh
	test -x $(BIN)/python || $(PY) -m venv $(VENV)
	$(BIN)/python -m pip install -q --disable-pip-version-check -e '.[test]'
	touch $(STAMP)

demo: setup
	bash scripts/demo.sh $(OUT)

# two workers, each test file on one of them (its module fixtures built once)
test: setup
	$(BIN)/python -m pytest -q -n 2 --dist loadfile tests

bench: setup
	$(BIN)/python bench/run_all.py

bench-coverage: setup
	$(BIN)/python bench/run_all.py coverage

clean:
	rm -rf out .pytest_cache
