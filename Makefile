# memmae: `make demo` and `make test` do all set-up on a fresh machine.
VENV   := .venv
PY     := $(VENV)/bin/python
DEPS   := $(VENV)/.deps-installed
BUILT  := $(VENV)/.memmae-built
SOURCES := $(shell find src python -name '*.rs' -o -name '*.py' -o -name '*.pyi') Cargo.toml Cargo.lock pyproject.toml

.PHONY: demo test install rust-test python-test lint nostd bench soak fuzz bigfile clean

$(PY):
	python3 -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip

$(DEPS): requirements-dev.lock | $(PY)
	$(PY) -m pip install --quiet -r requirements-dev.lock
	touch $@

# Builds the extension in release mode and installs the package into .venv
# (editable: python/memmae is imported, with _core built beside it).
$(BUILT): $(DEPS) $(SOURCES)
	$(VENV)/bin/maturin develop --release --quiet
	touch $@

install: $(BUILT)

demo: install
	$(VENV)/bin/memmae reproduce all --out out

rust-test:
	cargo test --release --locked

nostd:
	cargo build --no-default-features --lib --locked

python-test: install
	$(PY) -m pytest -q

lint: install
	cargo fmt --all --check
	cargo clippy --locked --all-targets -- -D warnings
	cargo clippy --locked --lib --features python -- -D warnings
	$(VENV)/bin/ruff check python tests
	$(VENV)/bin/ruff format --check python tests
	$(PY) -m mypy.stubtest memmae._core --allowlist stubtest-allowlist.txt

test: rust-test nostd python-test lint

# benchmarks (not part of `make test`): criterion, then the Python side with
# the optional comparison packages (FilterPy, numba) from requirements-bench.lock
bench: install
	$(PY) -m pip install --quiet -r requirements-bench.lock
	cargo bench --bench estimators
	$(VENV)/bin/memmae bench --json out/bench.json

# robustness runs (not part of `make test`): 1000 healthy wheel-hours with
# defective telemetry, 10,000 fuzzed inputs, a 200 MB telemetry file
soak: install
	$(PY) -m memmae.soak --wheel-hours 1000 --out out/soak
	$(PY) -m memmae.soak --wheel-hours 1000 --fdir on --out out/soak-fdir

fuzz: install
	$(PY) tests/test_fuzz.py 10000

bigfile: install
	$(PY) benches/big_telemetry.py --megabytes 200 --out out/bigfile

clean:
	rm -rf $(VENV) target out
