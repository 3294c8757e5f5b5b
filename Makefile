# One-command entry points. `make run` runs the main job, `make test` the test suite; both install
# what is missing first. `make run` needs only the build's Debian packages (bindgen, plot fonts)
# and builds only the three binaries and the FMU library it runs; `make test` adds chromium, the
# Python peers and cargo-nextest, and builds the rest of the workspace on top of the same build.
CARGO ?= cargo
RUN_PACKAGES := libclang-dev pkg-config fonts-dejavu-core
TEST_PACKAGES := $(RUN_PACKAGES) chromium
SUDO := $(shell [ "$$(id -u)" = 0 ] || echo sudo)
HIL := target/release/hil
VENV := .venv
# What `make run` runs: hil, plant-sim, controller and the FMU libraries (pendulum, FNN controller), without the
# zenoh link (two thirds of the dependency tree; make test builds it in).
RUN_CRATES := --no-default-features -p hil-bench -p plant-sim -p controller -p pendulum-fmu -p fnn-fmu

.PHONY: deps deps-run run test lint bench soak fuzz clean-runs

define apt_install
	@missing=""; for p in $(1); do dpkg -s $$p >/dev/null 2>&1 || missing="$$missing $$p"; done; \
	if [ -n "$$missing" ]; then \
		echo "installing:$$missing"; \
		$(SUDO) apt-get update -qq && DEBIAN_FRONTEND=noninteractive $(SUDO) apt-get install -y -qq $$missing; \
	fi
endef

deps-run:
	$(call apt_install,$(RUN_PACKAGES))

deps:
	$(call apt_install,$(TEST_PACKAGES))
	@command -v cargo-nextest >/dev/null 2>&1 || $(CARGO) install --locked cargo-nextest
	@[ -x $(VENV)/bin/fmpy ] && $(VENV)/bin/python -c "import libcosimpy" 2>/dev/null || { \
		echo "creating $(VENV) with the FMI peer tools (fmpy, libcosimpy)"; \
		python3 -m venv $(VENV) && $(VENV)/bin/pip install -q --upgrade pip && $(VENV)/bin/pip install -q fmpy libcosimpy; }
	@$(VENV)/bin/python -c "import mcap, junitparser" 2>/dev/null || { \
		echo "installing the readers the export tests use (mcap, junitparser) into $(VENV)"; \
		$(VENV)/bin/pip install -q mcap==1.3.1 junitparser==4.0.2; }
	@$(VENV)/bin/python -c "import fnn_hil_client, zenoh" 2>/dev/null || { \
		echo "installing the Python controller client (controller/python, iceoryx2==0.10.0, eclipse-zenoh==1.10.2) into $(VENV)"; \
		$(VENV)/bin/pip install -q -e './controller/python[zenoh]'; }

# The main job: a real-time two-process pendulum run and its latency-vs-budget report.
run: deps-run
	$(CARGO) build --release $(RUN_CRATES)
	$(HIL) fmu build
	$(HIL) run pendulum --wake event --rt-priority 10

# The CLI tests call the binaries (and pack the FMU library) of the same profile: build them first.
# nextest does not run doc tests: the rustdoc examples run after it.
test: deps
	$(CARGO) build --release --workspace
	$(HIL) fmu build
	$(CARGO) nextest run --cargo-profile release --workspace --no-fail-fast
	$(CARGO) test --release --doc --workspace

lint:
	$(CARGO) fmt --all -- --check
	$(CARGO) clippy --release --all-targets -- -D warnings
	RUSTDOCFLAGS="-D warnings" $(CARGO) doc --no-deps --workspace --release

bench: deps
	$(call apt_install,rt-tests)
	@command -v fmi-sim >/dev/null 2>&1 || $(CARGO) install --locked fmi-sim
	$(CARGO) build --profile fat --workspace
	target/fat/hil fmu build
	$(CARGO) bench --profile fat -p hil-bench --bench controller_step --bench offline --bench link --bench fmu --bench foreign --bench sweep
	cd bench/zenoh-shm && $(CARGO) run --release --locked

# One hour of real time (SOAK_S overrides): the plant's and controller's RSS stay flat.
soak: deps
	$(CARGO) build --profile fat --workspace
	$(CARGO) bench --profile fat -p hil-bench --bench soak

# cargo-fuzz targets (nightly): scenario, report, trajectory_csv, model_description, 10^6 runs each.
fuzz: deps
	@command -v cargo-fuzz >/dev/null 2>&1 || $(CARGO) install --locked cargo-fuzz
	tests/fuzz/run.sh

clean-runs:
	rm -rf runs
