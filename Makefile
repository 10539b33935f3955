# ttpjax: two commands set everything up on a fresh machine: `make demo` and `make test`.
PYTHON ?= python3
VENV   ?= .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed
DOCS_STAMP := $(VENV)/.installed-docs

.PHONY: venv demo test test-slow studies bench lint docs clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test,dev]'
	touch $(STAMP)

venv: $(STAMP)

demo: $(STAMP)
	$(BIN)/ttpjax demo

# The default suite's time is mostly XLA compiling small programs: it compiles them with
# the CPU backend's (LLVM's) optimisation off and, where this jaxlib has them (an unknown
# XLA flag aborts the process, so it is tried first), the older CPU fusion emitters,
# quicker to compile; values agree with the default compilation to rounding. test-slow
# compiles as users do.
FAST_COMPILE := --xla_backend_optimization_level=0
LEGACY_EMITTERS := --xla_cpu_use_fusion_emitters=false

test: $(STAMP)
	flags="$(FAST_COMPILE)"; \
	if XLA_FLAGS="$(LEGACY_EMITTERS)" $(BIN)/python -c "import jax.numpy as n; n.ones(1) + 1" \
	    >/dev/null 2>&1; then flags="$$flags $(LEGACY_EMITTERS)"; fi; \
	XLA_FLAGS="$$flags $$XLA_FLAGS" $(BIN)/python -m pytest -q -n 2 tests

test-slow: $(STAMP)
	$(BIN)/python -m pytest -q -n 2 -m slow tests

studies: $(STAMP)
	@for s in studies/[a-z]*.py; do echo "== $$s"; $(BIN)/python $$s || exit 1; done

bench: $(STAMP)
	@for b in benchmarks/bench_*.py; do echo "== $$b"; $(BIN)/python $$b || exit 1; done

lint: $(STAMP)
	$(BIN)/ruff check ttpjax tests benchmarks studies
	$(BIN)/lint-imports

$(DOCS_STAMP): $(STAMP)
	$(BIN)/python -m pip install --quiet -e '.[docs]'
	touch $(DOCS_STAMP)

# The API reference and the model pages, built offline into ./site/ (open site/index.html).
docs: $(DOCS_STAMP)
	NO_MKDOCS_2_WARNING=1 $(BIN)/mkdocs build --strict --site-dir site

clean:
	rm -rf $(VENV) ttpjax-demo .pytest_cache site
