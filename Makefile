# Two commands do all set-up on a fresh machine: `make demo` and `make test`.
PY      ?= python3
VENV    := .venv
BIN     := $(VENV)/bin
STAMP   := $(VENV)/.installed
TORCH   := torch==2.13.0

.PHONY: demo test test-all venv engines browser bench clean calvin

$(STAMP): pyproject.toml
	$(PY) -m venv $(VENV)
	$(BIN)/pip install -q --upgrade pip setuptools wheel
	$(BIN)/pip install -q $(TORCH)
	$(BIN)/pip install -q -e '.[dev,probes,robot]'
	touch $(STAMP)

venv: $(STAMP)

engines: $(STAMP)
	$(BIN)/videoworld engines --install

demo: engines
	bash runs/cpu_demo.sh

# Debian's Chromium renders the run report in a test (skipped when it cannot be installed)
browser:
	@command -v chromium >/dev/null || { [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null && \
	  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium >/dev/null; } || \
	  echo "chromium not installed: the report screenshot test will skip"

test: engines browser
	$(BIN)/python -m pytest -q

# the suite and its slow tier (long learning checks, `-m slow`)
test-all: engines browser
	$(BIN)/python -m pytest -q -m "slow or not slow"

bench: engines
	$(BIN)/python benchmarks/rules.py
	$(BIN)/python benchmarks/render.py
	$(BIN)/python benchmarks/selfplay.py
	$(BIN)/python benchmarks/train.py
	$(BIN)/python benchmarks/generate.py
	$(BIN)/python benchmarks/katanet.py

# CALVIN's own simulator (not on the package index): make calvin CALVIN=PATH|ARCHIVE.tar.gz|GIT_URL
calvin: $(STAMP)
	@test -n "$(CALVIN)" || { echo "usage: make calvin CALVIN=PATH|ARCHIVE|URL (e.g. https://github.com/mees/calvin_env)"; exit 2; }
	bash scripts/install_calvin.sh "$(CALVIN)" $(BIN)

clean:
	rm -rf $(VENV) build *.egg-info src/*.egg-info
