# The single entry point: `make test` is what CI runs (.ci/run) and what the README gives.
PYTHON ?= python3
VENV ?= .venv
PY := $(VENV)/bin/python
export HYPOTHESIS_PROFILE ?= ci

.PHONY: install dev test test-rust test-python bench lint check demo clean

$(VENV)/.created:
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	touch $@

## Build the wheel (Rust core in release mode) and install it with the test extras.
install: $(VENV)/.created
	$(PY) -m pip install -q ".[test,dask]"

## Developer build into the venv (re-run after changing Rust code).
dev: $(VENV)/.created
	$(PY) -m pip install -q maturin
	$(PY) -m pip install -q -e ".[test,dask]"

test-rust:
	cargo test -q

## pytest exit code 5 means no test was collected: that is a broken suite, not a pass.
test-python:
	@$(PY) -m pytest -q -p no:cacheprovider; rc=$$?; \
	if [ $$rc -eq 5 ]; then echo "pytest collected no tests: failing"; exit 1; fi; exit $$rc

test: install check test-rust test-python

bench: install
	$(PY) -m pip install -q ".[bench]"
	cargo bench --bench kernels -- --warm-up-time 1 --measurement-time 2
	$(PY) -m pytest -q -p no:cacheprovider benches/bench_python.py --benchmark-only \
		--benchmark-group-by=group --benchmark-columns=median,iqr,rounds
	$(VENV)/bin/uwbphase bench

lint:
	cargo fmt --check
	cargo clippy --all-targets --all-features -- -D warnings
	$(VENV)/bin/ruff check python tests benches
	$(VENV)/bin/ruff format --check python tests benches

## The gate of `make test`: lint, and the stub python/uwbphase/_core.pyi against the built
## module (allowlist: .ci/stubtest-allowlist.txt, only what a stub cannot express).
check: install lint
	$(PY) -m mypy.stubtest uwbphase._core --allowlist .ci/stubtest-allowlist.txt

demo: install
	$(VENV)/bin/uwbphase demo

clean:
	rm -rf target $(VENV) uwbphase-report
