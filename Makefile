# The single entry point: `make test` is what CI runs (.ci/run) and what the README gives.
PYTHON ?= python3
VENV ?= .venv
PY := $(VENV)/bin/python
export HYPOTHESIS_PROFILE ?= ci
# wheel: build tools in their own venv; the wheel smoke test's interpreters (abi3: >= 3.11)
TOOLS ?= .tools
DIST ?= dist
PYENV_VERSIONS ?= $(HOME)/.pyenv/versions
SMOKE_PYTHONS ?= $(firstword $(wildcard $(PYENV_VERSIONS)/3.11.*/bin/python3)) \
	$(firstword $(wildcard $(PYENV_VERSIONS)/3.12.*/bin/python3)) \
	$(firstword $(wildcard $(PYENV_VERSIONS)/3.13.*/bin/python3))

.PHONY: install dev test test-rust test-python wheel wheel-smoke bench lint check demo clean

$(VENV)/.created:
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	touch $@

## Build the release wheel (make wheel) and install it with the test extras.
install: $(VENV)/.created wheel
	$(PY) -m pip install -q --force-reinstall --no-deps $(DIST)/uwbphase-*.whl
	$(PY) -m pip install -q "$$(ls $(DIST)/uwbphase-*.whl)[test,dask]"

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

$(TOOLS)/.created:
	$(PYTHON) -m venv $(TOOLS)
	$(TOOLS)/bin/python -m pip install -q "maturin>=1.9,<2" "ziglang==0.13.0.post1" "auditwheel>=6"
	touch $@

## The release wheel into dist/: abi3 (one wheel for CPython >= 3.11), manylinux2014 (linked
## by zig against glibc 2.17), stripped; the sdist beside it; auditwheel names the tag.
wheel: $(TOOLS)/.created
	rm -rf $(DIST)
	PATH="$(abspath $(TOOLS))/bin:$$PATH" maturin build --release --zig \
		--compatibility manylinux2014 --out $(DIST)
	$(TOOLS)/bin/maturin sdist --out $(DIST)
	$(TOOLS)/bin/auditwheel show $(DIST)/*.whl

## The wheel in fresh venvs of $(SMOKE_PYTHONS), no Rust on PATH: simulate, track, check.
wheel-smoke: wheel
	bash .ci/smoke-wheel $(DIST) $(SMOKE_PYTHONS)

test: install check test-rust test-python wheel-smoke

bench: install
	$(PY) -m pip install -q "$$(ls $(DIST)/uwbphase-*.whl)[bench]"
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
	rm -rf target $(VENV) $(TOOLS) $(DIST) uwbphase-report
