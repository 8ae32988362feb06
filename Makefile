# Two commands (README quick start):
#   make run    set up .venv and run the main job: the dashboard, with a paper run training
#   make test   set up .venv with the test tools and run the test suite
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: run test lint bench reproduce sweep clean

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
	$(BIN)/python -m pytest

bench: $(STAMP)
	$(BIN)/snakecpg bench

reproduce: $(STAMP)
	$(BIN)/snakecpg reproduce --seeds 5 --jobs 2

sweep: $(STAMP)
	$(BIN)/snakecpg sweep --seeds 5 --jobs 2

clean:
	rm -rf $(VENV) .pytest_cache .ruff_cache
