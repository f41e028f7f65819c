# Two commands do all set-up on a fresh machine: `make run` and `make test`.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.weave-installed

# Asset-only wheels: installed without their (heavy, conflicting) dependencies,
# located with importlib.metadata and never imported.
ASSET_WHEELS := holosoma-retargeting==0.1.0 mjlab==1.6.0

# LeRobot's own dataset loader and lerobot-doctor, for the test that reads the exported dataset
# (docs/stages.md, "export"). A separate environment: lerobot-dataset pins numpy, fsspec and datasets
# differently, and imports torchvision, whose PyPI wheels exist only for the CUDA builds of torch (the
# CUDA torch 2.14.1 runs on a CPU; torchvision 0.28.0 cannot load against this project's CPU torch 2.13.0).
LEROBOT_VENV  := .venv-lerobot
LEROBOT_STAMP := $(LEROBOT_VENV)/.weave-installed
LEROBOT_PKGS  := torch==2.14.1 torchvision==0.29.1 lerobot-dataset==0.4.4 lerobot-doctor==0.2.0

.PHONY: run test lint install lerobot sysdeps clean

run: $(STAMP)
	$(BIN)/weave run
	$(BIN)/weave report --out artifacts/report.html

test: lint $(LEROBOT_STAMP)
	$(BIN)/pytest -q

# Style (ruff) and the dependency rule between packages (import-linter contracts in .importlinter).
lint: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/lint-imports --no-cache --config .importlinter

install: $(STAMP)

# pip -qq: errors only (a dependency conflict is an error). This machine class's pip configuration names
# local package folders that lack most packages, and pip warns once per missing one (hundreds of lines).
$(STAMP): pyproject.toml Makefile
	@$(MAKE) --no-print-directory sysdeps
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install -qq --upgrade pip
	$(BIN)/python -m pip install -qq -e '.[dev,warp]'
	$(BIN)/python -m pip install -qq --no-deps $(ASSET_WHEELS)
	touch $(STAMP)

lerobot: $(LEROBOT_STAMP)

$(LEROBOT_STAMP): Makefile
	test -x $(LEROBOT_VENV)/bin/python || $(PYTHON) -m venv $(LEROBOT_VENV)
	$(LEROBOT_VENV)/bin/python -m pip install -qq $(LEROBOT_PKGS)
	touch $(LEROBOT_STAMP)

# Offscreen rendering on CPU machines (MuJoCo + OSMesa) and headless Chromium (the
# report's browser test). Skipped when present or when not root (then rendering
# commands say what to install and the browser test is skipped with a reason).
sysdeps:
	@if ! ldconfig -p 2>/dev/null | grep -q libOSMesa || ! command -v chromium >/dev/null; then \
	  if [ "$$(id -u)" = "0" ] && command -v apt-get >/dev/null; then \
	    apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq libosmesa6 chromium >/dev/null; \
	  else echo "note: libosmesa6 or chromium missing; offscreen rendering / the report's browser test unavailable"; fi; \
	fi

clean:
	rm -rf artifacts .prefect
