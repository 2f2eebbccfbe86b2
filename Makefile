# Two commands do all set-up on a fresh machine:
#   make demo   - the main job on a built-in default
#   make test   - the test suite
# Both create .venv from pyproject.toml when it is missing.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed
export NUMBA_CACHE_DIR ?= $(CURDIR)/.numba_cache
export MPLBACKEND ?= Agg

.PHONY: venv demo test verify bench clean

venv: $(STAMP)

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip "setuptools>=77" wheel
	$(BIN)/python -m pip install --quiet -e '.[test,distributed,nbody]'
	touch $(STAMP)

demo: $(STAMP)
	$(BIN)/python -m sph.demo

# one pytest process per logical CPU (pytest-xdist): most of the suite's time is numba compiling the
# kernels' variants, one core each
test: $(STAMP)
	$(BIN)/python -m pytest -q -n logical

verify: $(STAMP)
	$(BIN)/python -m pytest -q -m verify
	$(BIN)/python -m benchmarks.verify

bench: $(STAMP)
	$(BIN)/python -m benchmarks.run

clean:
	rm -rf $(VENV) .numba_cache build *.egg-info
