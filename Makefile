# Documented entry points. `demo`, `test` and `bench` run `setup` first, so each works on a fresh clone.
# The interpreter .venv is made with: CPython 3.12 (Jazzy's platform, Ubuntu 24.04) or 3.11, the first of
# python3.12, python3.11 found on PATH; `make setup PYTHON=/path/to/python3.11` picks one. The pins in
# constraints.txt hold for both. An existing .venv keeps the Python it was made with (`make clean` to change it).
PYTHON ?=
PYTHON_CANDIDATES := python3.12 python3.11
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.setup-done
# Message packages not on PyPI (tf2_msgs), generated into .venv by tools/build_msgs.sh after the pip installs.
MSGS_STAMP := $(VENV)/.msgs-done
MSGS_SOURCES := tools/build_msgs.sh $(wildcard tools/msgs/tf2_msgs/*.* tools/msgs/tf2_msgs/msg/*.msg)
PACKAGES := irb_model irb_common irb_sim irb_bags irb_ident irb_control irb_driver

.PHONY: setup demo test check faults bench lint clean

# Shell function: the major.minor of interpreter $1, nothing (and non-zero) if it does not run.
VERSION_FN := version() { "$$1" -c 'import sys; print("%d.%d" % sys.version_info[:2])' 2>/dev/null; }
# An explicit PYTHON= must match the Python of an existing .venv (checked even when .venv is up to date).
CHECK_VENV_PYTHON := if [ -n "$(PYTHON)" ] && [ -x $(BIN)/python ] && have=$$(version $(BIN)/python) \
		&& [ "$$(version '$(PYTHON)')" != "$$have" ]; then \
		echo "make setup: $(VENV) was made with Python $$have, PYTHON=$(PYTHON) is \
		$$(v=$$(version '$(PYTHON)') && echo "Python $$v" || echo 'not a runnable Python'); \
		make clean first to switch"; exit 1; fi

setup: $(STAMP) $(MSGS_STAMP)
	@$(VERSION_FN); $(CHECK_VENV_PYTHON)

$(STAMP): requirements.txt constraints.txt $(foreach p,$(PACKAGES),src/$(p)/setup.py src/$(p)/setup.cfg src/$(p)/package.xml)
	@$(VERSION_FN); $(CHECK_VENV_PYTHON); \
	if [ -n "$(PYTHON)" ]; then \
		py='$(PYTHON)'; \
		command -v "$$py" >/dev/null || { echo "make setup: PYTHON=$$py not found"; exit 1; }; \
		version "$$py" >/dev/null || { echo "make setup: PYTHON=$$py does not run: $$("$$py" -V 2>&1 | head -n 1)"; exit 1; }; \
	else \
		py=; for candidate in $(PYTHON_CANDIDATES); do \
			version $$candidate >/dev/null && { py=$$candidate; break; }; done; \
	fi; \
	if [ -x $(BIN)/python ]; then \
		version $(BIN)/python >/dev/null || { echo "make setup: $(BIN)/python does not run; make clean, then make setup"; exit 1; }; \
		echo "make setup: updating $(VENV) ($$($(BIN)/python -V))"; \
	else \
		[ -n "$$py" ] || { echo "make setup: no CPython 3.12 or 3.11 runs from PATH (tried $(PYTHON_CANDIDATES)); install one, or run make setup PYTHON=/path/to/python3.12"; exit 1; }; \
		case "$$(version "$$py")" in 3.11|3.12) ;; \
			*) echo "make setup: $$py is Python $$(version "$$py"); the pins in constraints.txt are for CPython 3.11 and 3.12"; exit 1;; esac; \
		echo "make setup: creating $(VENV) with $$py ($$("$$py" -V), $$(command -v "$$py"))"; \
		"$$py" -m venv $(VENV); \
	fi
	$(BIN)/python -m pip install --disable-pip-version-check -q -r requirements.txt -c constraints.txt
	$(BIN)/python -m pip install --disable-pip-version-check -q --no-deps --no-build-isolation \
		$(foreach p,$(PACKAGES),-e src/$(p))
	@# setup.cfg puts node executables in lib/PKG/ (the `ros2 run` layout); link them onto the venv's PATH too.
	for exe in $(VENV)/lib/irb_*/*; do [ -f "$$exe" ] && ln -sf "$$(realpath $$exe)" $(BIN)/; done; true
	@# The arm plant's compiled step, compiled once into numba's cache (about 10 s), not in the first run.
	@echo "make setup: compiling the arm plant's step (numba, once)"
	$(BIN)/python -m irb_model.arm_kernels
	touch $@

# Without cmake, a C++ compiler or make this prints one line saying what to install and leaves no stamp (the rest of
# the suite works without tf2_msgs; the next make setup tries again).
$(MSGS_STAMP): $(STAMP) $(MSGS_SOURCES)
	@bash tools/build_msgs.sh $(VENV) $@

demo: setup
	$(BIN)/python tools/demo.py

lint: setup
	$(BIN)/ruff check src test tools

# Both lanes: the unit lane on both cores (as make check), then the integration lane in one process, its DDS and
# real-time cases one after another (docs/tests.md); the fault table of out/faults/ holds the cases of both.
test: lint
	status=0; \
	OPENBLAS_NUM_THREADS=1 $(BIN)/python -m pytest -m "not integration" -n 2 --durations=10 test || status=$$?; \
	IRB_FAULTS_APPEND=1 $(BIN)/python -m pytest -m integration --durations=20 test || status=$$?; \
	exit $$status

# The unit lane: ROS-free tests in process; conftest marks integration every test that uses a DDS fixture or
# starts a child process (run_process, fake_egm), and fails a unit test that starts one anyway (docs/tests.md).
# Two pytest-xdist workers (the machine's two cores), OpenBLAS on one thread each (no oversubscription).
check: lint
	OPENBLAS_NUM_THREADS=1 $(BIN)/python -m pytest -m "not integration" -n 2 --durations=15 test

faults: setup
	$(BIN)/python -m pytest -m faults test

bench: setup
	$(BIN)/python tools/bench.py

clean:
	rm -rf $(VENV) build install log src/*/*.egg-info
