# `make test` and `make demo` set up .venv on first use, then run.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed
# test files run on this many processes (pytest-xdist; one file stays on one process)
TEST_WORKERS ?= 2

.PHONY: test demo bench docs clean

$(STAMP): pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[all,test,docs]'
	touch $(STAMP)

# No persistent JAX compilation cache in the tests (conftest.py sets QUANTGRAPH_CACHE_DIR=off, which
# the processes they start inherit; tests/test_cache.py checks the cache in processes of its own):
# sharing one between the workers saved about a fifth of the suite's time, but XLA aborted a worker,
# twice in about ten full runs and not reproducibly, inside the cache's executable.serialize().
test: $(STAMP)
	$(PY) -m pytest -q -n $(TEST_WORKERS) --dist loadfile

demo: $(STAMP)
	$(VENV)/bin/quantgraph demo

# the documentation site, into site/ (tests/test_docs.py builds it strictly inside make test)
docs: $(STAMP)
	NO_MKDOCS_2_WARNING=1 $(VENV)/bin/mkdocs build --strict

bench: $(STAMP)
	$(PY) experiments/benchmark.py

clean:
	rm -rf $(VENV) .pytest_cache site
