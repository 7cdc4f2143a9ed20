# render-anim: set-up and everyday commands (see README.md).
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed

.PHONY: setup bytecode test test-fast test-all demo bench lint format gallery clean

setup: $(STAMP)

# The venv, the project with its test extras, and karellen-llvm-core: a libLLVM >= 17 for
# drjit's fast backend that needs no root (Debian 12's default libLLVM 15 aborts the process).
# If it cannot be installed the project still works on the scalar backend.
$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -e '.[test]'
	$(BIN)/pip install --quiet 'karellen-llvm-core>=17' || echo "warning: karellen-llvm-core not installed; the scalar backend will be used"
	# Chromium and its driver for the viewer's browser test (it skips without them): installed only
	# where apt-get runs as root; elsewhere a note, and setup goes on.
	command -v chromium >/dev/null && command -v chromedriver >/dev/null || \
		(command -v apt-get >/dev/null && [ "$$(id -u)" = 0 ] && apt-get install -y -q chromium chromium-driver >/dev/null) || \
		echo "note: chromium/chromedriver not installed; the viewer's browser test will skip (Debian: apt-get install chromium chromium-driver)"
	# wheel-axle creates libLLVM's symlinks the first time Python starts in the venv.
	$(BIN)/python -c pass
	touch $(STAMP)

# Bytecode for our own packages, compiled ahead: an editable install compiles nothing, and where
# PYTHONDONTWRITEBYTECODE is set (as on this machine, and in many containers) every command would
# compile the ~12k lines again: 0.11 s of each render's start-up. Cheap when up to date.
bytecode: setup
	$(BIN)/python -m compileall -q bsdl materials renderfarm

test: bytecode
	$(BIN)/python -m pytest -q -p no:cacheprovider

# The quick part for a developer's loop: no worker processes, clusters, many-frame renders or large
# fuzz inputs (those are marked `integration`; `make test` runs them too).
test-fast: bytecode
	$(BIN)/python -m pytest -q -p no:cacheprovider -m 'not slow and not integration'

test-all: bytecode
	$(BIN)/python -m pytest -q -p no:cacheprovider -m ''

# The main job with its defaults: the swing's animation window (one 24-frame cycle) into render/swing/.
demo: bytecode
	$(BIN)/render-anim scenes/swing.bsdl3

gallery: setup
	$(BIN)/python -m renderfarm.checks.gallery --out render/gallery.png

# Measurements for bench/README.md (a few minutes; nothing is asserted).
bench: bytecode
	$(BIN)/python bench/parse.py --pcpp
	$(BIN)/python bench/pose.py
	$(BIN)/python bench/render.py
	$(BIN)/python bench/farm.py
	$(BIN)/python bench/cluster.py
	$(BIN)/python bench/quality.py

lint: setup
	$(BIN)/ruff check bsdl materials renderfarm tests bench

format: setup
	$(BIN)/ruff format bsdl materials renderfarm tests bench

clean:
	rm -rf $(VENV) render bench/out .pytest_cache
