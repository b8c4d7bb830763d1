# Documented entry points. `demo`, `test` and `bench` run `setup` first, so each works on a fresh clone.
PYTHON ?= python3.11  # the pins in constraints.txt are for CPython 3.11
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.setup-done
PACKAGES := irb_model irb_common irb_sim irb_ident irb_control

.PHONY: setup demo test faults bench lint clean

setup: $(STAMP)

$(STAMP): requirements.txt constraints.txt $(foreach p,$(PACKAGES),src/$(p)/setup.py src/$(p)/setup.cfg src/$(p)/package.xml)
	@command -v $(PYTHON) >/dev/null || { echo "make setup: $(PYTHON) not found; install CPython 3.11 or run make PYTHON=/path/to/python3.11"; exit 1; }
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --disable-pip-version-check -q -r requirements.txt -c constraints.txt
	$(BIN)/python -m pip install --disable-pip-version-check -q --no-deps --no-build-isolation \
		$(foreach p,$(PACKAGES),-e src/$(p))
	@# setup.cfg puts node executables in lib/PKG/ (the `ros2 run` layout); link them onto the venv's PATH too.
	for exe in $(VENV)/lib/irb_*/*; do [ -f "$$exe" ] && ln -sf "$$(realpath $$exe)" $(BIN)/; done; true
	touch $@

demo: setup
	$(BIN)/python tools/demo.py

lint: setup
	$(BIN)/ruff check src test tools

test: lint
	$(BIN)/python -m pytest test

faults: setup
	$(BIN)/python -m pytest -m faults test

bench: setup
	$(BIN)/python tools/bench.py

clean:
	rm -rf $(VENV) build install log src/*/*.egg-info
