# The README's two commands: `make run` (the main job on the default example) and
# `make test`. Both create the virtual environment .venv by themselves.
PYTHON ?= python3
VENV   ?= .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed-stamp

.PHONY: run test test-all clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --disable-pip-version-check -e '.[images,test,plot,dask,repl,denoise]'
	touch $(STAMP)

run: $(STAMP)
	$(BIN)/shd tune examples/checkerboard.shd --scene plane --size 240x160 --minutes 2 \
	    -o out/tune-checkerboard

# Both cores: pytest-xdist workers share one build cache (tests/conftest.py). WORKERS=0 runs
# in this process (for --pdb or -x); extra pytest options go in PYTEST_ARGS.
WORKERS ?= auto
PYTEST  := $(BIN)/python -m pytest -n $(WORKERS) --dist worksteal $(PYTEST_ARGS)

test: $(STAMP)
	$(PYTEST)

test-all: $(STAMP)
	$(PYTEST) -m ''

clean:
	rm -rf $(VENV) out .pytest_cache .hypothesis
