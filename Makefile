# memmae: `make demo` and `make test` do all set-up on a fresh machine.
VENV   := .venv
PY     := $(VENV)/bin/python
RUNTIME := $(VENV)/.runtime-installed
DEPS   := $(VENV)/.deps-installed
BUILT  := $(VENV)/.memmae-built
SOURCES := $(shell find src python -name '*.rs' -o -name '*.py' -o -name '*.pyi') Cargo.toml Cargo.lock pyproject.toml

.PHONY: demo test install dev rust-test python-test lint nostd cross embedded basilisk basilisk-validation docs notebook bench soak fuzz bigfile clean

$(PY):
	python3 -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip

# what the package needs to build and run (all `make demo` installs)
$(RUNTIME): requirements.lock | $(PY)
	$(PY) -m pip install --quiet -r requirements.lock
	touch $@

# the developer toolchain on top: pytest, linters, Dask, the docs and notebook tools
$(DEPS): requirements-dev.lock $(RUNTIME)
	$(PY) -m pip install --quiet -r requirements-dev.lock
	touch $@

# Builds the extension in release mode and installs the package into .venv
# (editable: python/memmae is imported, with _core built beside it).
$(BUILT): $(RUNTIME) $(SOURCES)
	$(VENV)/bin/maturin develop --release --quiet
	touch $@

install: $(BUILT)

dev: $(BUILT) $(DEPS)

demo: install
	$(VENV)/bin/memmae reproduce all --out out

rust-test:
	cargo test --release --locked
	# the single-precision banks (feature f32-filters): the filter, bank and
	# estimator tests with tolerances scaled to f32's rounding
	cargo test --release --locked --features f32-filters --lib --test estimation --test diagnosers

nostd:
	cargo build --no-default-features --lib --locked

# the no_std core for a flight-class processor (Cortex-M4F, hard float)
EMBEDDED_TARGET := thumbv7em-none-eabihf
cross:
	rustup target list --installed | grep -qx $(EMBEDDED_TARGET) || rustup target add $(EMBEDDED_TARGET)
	cargo build --release --no-default-features --lib --locked --target $(EMBEDDED_TARGET)

# the firmware in embedded/ on QEMU's Cortex-M4F board against the host,
# bit for bit; per-step cost and image size (installs qemu-system-arm
# with apt-get when it is missing and that is possible)
embedded: cross
	embedded/check.sh
	embedded/check.sh f32-filters

python-test: dev
	$(PY) -m pytest -q

lint: dev
	cargo fmt --all --check
	cargo clippy --locked --all-targets -- -D warnings
	cargo clippy --locked --lib --features python -- -D warnings
	cargo clippy --locked --all-targets --features f32-filters -- -D warnings
	cd embedded && cargo fmt --check && cargo clippy --locked --release -- -D warnings
	$(VENV)/bin/ruff check python tests tests_basilisk docs
	$(VENV)/bin/ruff format --check python tests tests_basilisk docs
	$(PY) -m mypy.stubtest memmae._core --allowlist stubtest-allowlist.txt

# Basilisk (bsk) in its own environment: it pins older pandas, matplotlib,
# tqdm and pillow than the development lock. memmae is installed there too;
# `.venv-basilisk/bin/memmae simulate --engine basilisk ...` is the command.
BSK_VENV := .venv-basilisk
$(BSK_VENV)/bin/python:
	python3 -m venv $(BSK_VENV)
	$(BSK_VENV)/bin/python -m pip install --quiet --upgrade pip

$(BSK_VENV)/.deps-installed: requirements-basilisk.lock | $(BSK_VENV)/bin/python
	$(BSK_VENV)/bin/python -m pip install --quiet -r requirements-basilisk.lock
	touch $@

$(BSK_VENV)/.memmae-built: $(BSK_VENV)/.deps-installed $(SOURCES)
	VIRTUAL_ENV=$(CURDIR)/$(BSK_VENV) $(BSK_VENV)/bin/maturin develop --release --quiet
	touch $@

# memmae in a Basilisk simulation (tests_basilisk/, in .venv-basilisk)
basilisk: $(BSK_VENV)/.memmae-built
	$(BSK_VENV)/bin/python -m pytest -q -p no:cacheprovider tests_basilisk

# the Basilisk validation table (20 flights, 5 h healthy; about 1.5 min;
# not part of `make test`): out/basilisk/validation.md
basilisk-validation: $(BSK_VENV)/.memmae-built
	$(BSK_VENV)/bin/python -m memmae.basilisk_validation --out out/basilisk

# the documentation site in site/ (MkDocs, warnings are errors), with the
# Rust API reference from rustdoc (warnings are errors too) under rust/
docs: dev
	RUSTDOCFLAGS="-D warnings" cargo doc --no-deps --lib --locked
	rm -rf docs/rust && cp -r target/doc docs/rust
	NO_MKDOCS_2_WARNING=1 $(VENV)/bin/mkdocs build --strict --site-dir site

# the example notebook, executed from top to bottom (outside pytest)
notebook: dev
	$(PY) docs/run_notebook.py docs/examples/quickstart.ipynb

test: rust-test nostd embedded python-test basilisk lint docs notebook

# benchmarks (not part of `make test`): criterion, then the Python side with
# the optional comparison packages (FilterPy, numba) from requirements-bench.lock
bench: dev
	$(PY) -m pip install --quiet -r requirements-bench.lock
	cargo bench --bench estimators
	$(VENV)/bin/memmae bench --json out/bench.json

# robustness runs (not part of `make test`): 1000 healthy wheel-hours with
# defective telemetry, 10,000 fuzzed inputs, a 200 MB telemetry file
soak: dev
	$(PY) -m memmae.soak --wheel-hours 1000 --out out/soak
	$(PY) -m memmae.soak --wheel-hours 1000 --fdir on --out out/soak-fdir

fuzz: dev
	$(PY) tests/test_fuzz.py 10000

bigfile: install
	$(PY) benches/big_telemetry.py --megabytes 200 --out out/bigfile

clean:
	rm -rf $(VENV) $(BSK_VENV) target out site
