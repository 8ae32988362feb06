# Two commands (README quick start):
#   make run    set up .venv with what the dashboard needs and run the main job: the dashboard,
#               with a paper run training
#   make test   set up .venv with the test tools and run the fast suite (at most 3 minutes on 2 cores)
# and, for CI and before a release:
#   make test-slow  the slow and browser tests (a full served run, load, kills, Ray, chromium)
#   make test-all   every test
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
# One stamp per install: `make run` installs the package alone, `make test` its test extras too, and
# neither stamp stands in for the other.
RUN_STAMP := $(VENV)/.installed-run
TEST_STAMP := $(VENV)/.installed-test
FAST := not slow and not browser

.PHONY: run test test-slow test-all lint bench reproduce sweep vendor clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip

$(RUN_STAMP): pyproject.toml | $(BIN)/python
	$(BIN)/pip install --quiet -e .
	touch $@

$(TEST_STAMP): pyproject.toml | $(BIN)/python
	$(BIN)/pip install --quiet -e '.[test]'
	touch $@

run: $(RUN_STAMP)
	$(BIN)/snakecpg serve

# The browser tests drive Debian's chromium (never a downloaded browser build).
CHROMIUM := /usr/bin/chromium
$(CHROMIUM):
	@if [ "$$(id -u)" = 0 ]; then \
		apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium; \
	else \
		echo "The browser tests need Debian's chromium: sudo apt-get install chromium"; exit 1; \
	fi

lint: $(TEST_STAMP)
	$(BIN)/ruff check snakecpg sim learning server tests
	$(BIN)/ruff format --check snakecpg sim learning server tests

test: $(TEST_STAMP) lint
	$(BIN)/python -m pytest -m "$(FAST)"

# The render tests draw with MuJoCo's offscreen renderer on Mesa's software EGL (MUJOCO_GL=egl).
MESA_EGL := /usr/share/glvnd/egl_vendor.d/50_mesa.json
$(MESA_EGL):
	@if [ "$$(id -u)" = 0 ]; then \
		apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq libegl1 libgl1-mesa-dri; \
	else \
		echo "The render tests need Mesa's EGL: sudo apt-get install libegl1 libgl1-mesa-dri"; exit 1; \
	fi

test-slow: $(TEST_STAMP) $(CHROMIUM) $(MESA_EGL)
	$(BIN)/python -m pytest -m "slow or browser" --durations=20

test-all: $(TEST_STAMP) $(CHROMIUM) $(MESA_EGL) lint
	$(BIN)/python -m pytest

bench: $(RUN_STAMP)
	$(BIN)/snakecpg bench

reproduce: $(RUN_STAMP)
	$(BIN)/snakecpg reproduce --seeds 5 --jobs 2

sweep: $(RUN_STAMP)
	$(BIN)/snakecpg sweep --seeds 5 --jobs 2

# The page's plotting library, vendored (the page fetches nothing from the internet).
UPLOT ?= 1.6.32
vendor:
	rm -rf .vendor-tmp && mkdir .vendor-tmp
	cd .vendor-tmp && npm pack --silent uplot@$(UPLOT) && tar xzf uplot-$(UPLOT).tgz
	cp .vendor-tmp/package/dist/uPlot.iife.min.js .vendor-tmp/package/dist/uPlot.min.css web/vendor/
	cp .vendor-tmp/package/LICENSE web/vendor/uPlot.LICENSE
	rm -rf .vendor-tmp

clean:
	rm -rf $(VENV) .pytest_cache .ruff_cache
