# Two commands (README quick start):
#   make run    set up .venv and run the main job: the dashboard, with a paper run training
#   make test   set up .venv with the test tools and run the test suite
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: run test lint bench reproduce sweep vendor clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -e '.[test]'
	touch $(STAMP)

run: $(STAMP)
	$(BIN)/snakecpg serve

# The browser tests drive Debian's chromium (never a downloaded browser build).
CHROMIUM := /usr/bin/chromium
$(CHROMIUM):
	@if [ "$$(id -u)" = 0 ]; then \
		apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium; \
	else \
		echo "The browser tests need Debian's chromium: sudo apt-get install chromium"; exit 1; \
	fi

test: $(STAMP) $(CHROMIUM)
	$(BIN)/ruff check sim learning server tests
	$(BIN)/ruff format --check sim learning server tests
	$(BIN)/python -m pytest

bench: $(STAMP)
	$(BIN)/snakecpg bench

reproduce: $(STAMP)
	$(BIN)/snakecpg reproduce --seeds 5 --jobs 2

sweep: $(STAMP)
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
