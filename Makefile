# The README's two commands: `make run` (the main job on the default example) and
# `make test`. Both create the virtual environment .venv by themselves.
PYTHON ?= python3
VENV   ?= .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed-stamp

.PHONY: run test test-all clean debs

EXTRAS     := images,test,plot,dask,repl,denoise,qmc,gpu,browser
RUN_EXTRAS := images,plot
RUN_STAMP  := $(VENV)/.installed-run-stamp

# uv downloads in parallel and compiles the bytecode on every core: 24 s from an empty cache
# on a 2-core machine, where pip took 47 s. If uv cannot be installed, pip does the job.
# $(call install,EXTRAS): shd and those extras into the virtual environment.
define install
	test -x $(BIN)/python || $(PYTHON) -m venv --without-pip $(VENV)
	if $(PYTHON) -m pip --python $(BIN)/python install --quiet --disable-pip-version-check uv; \
	then $(BIN)/uv pip install --quiet --python $(BIN)/python --compile-bytecode -e '.[$(1)]'; \
	else $(BIN)/python -m ensurepip --default-pip >/dev/null && \
	     $(BIN)/python -m pip install --quiet --disable-pip-version-check -e '.[$(1)]'; fi
endef

# Everything, for the tests; the main job needs only what `shd tune` uses (images, plot), so
# a fresh `make run` does not wait for the test tools, Dask, OpenCV and the REPL.
$(STAMP): pyproject.toml
	$(call install,$(EXTRAS))
	touch $(STAMP) $(RUN_STAMP)

$(RUN_STAMP): pyproject.toml
	$(call install,$(RUN_EXTRAS))
	touch $(RUN_STAMP)

# The demo: zigzag on the plane, where smoothing beats pattern supersampling at SS4..SS16's
# errors and not at SS2's (results/suite/README.md). A small search (population 24, 10
# generations, both searches complete, then extra generations of ours) in 75 s keeps the
# whole job, the install included, within 3 minutes on 2 cores; the paper's search is
# population 40, 20 generations (shd tune's defaults).
run: $(RUN_STAMP)
	$(BIN)/shd tune examples/zigzag.shd --scene plane --size 240x160 --minutes 1.25 \
	    --population 24 --generations 10 -o out/tune-zigzag

# Both cores: pytest-xdist workers share one build cache (tests/conftest.py). WORKERS=0 runs
# in this process (for --pdb or -x); extra pytest options go in PYTEST_ARGS.
WORKERS ?= auto
PYTEST  := $(BIN)/python -m pytest -n $(WORKERS) --dist loadgroup $(PYTEST_ARGS)

# Bytecode first: every worker and every shd the tests start then reads it, even where
# PYTHONDONTWRITEBYTECODE is set (it is on some machines; Python then recompiles each file
# in each process).
COMPILE := $(BIN)/python -m compileall -q -j 0 lang backend_c backend_glsl render tuner cli bench tests

# What the GLSL tests draw with (a software OpenGL through EGL: Mesa's llvmpipe), check with
# (glslangValidator) and view the report in (chromium, for WebGL2): installed when missing
# and make runs as root on Debian; otherwise those tests skip, saying what to install.
DEB_PACKAGES := libegl1 libegl-mesa0 libgl1-mesa-dri libgles2 glslang-tools chromium

debs:
	@missing=$$(for p in $(DEB_PACKAGES); do dpkg-query -W -f='$${db:Status-Status}\n' $$p 2>/dev/null \
	    | grep -qx installed || echo $$p; done); \
	if [ -z "$$missing" ]; then :; \
	elif [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null; then \
	    echo "installing Debian packages:" $$missing; \
	    export DEBIAN_FRONTEND=noninteractive; \
	    apt-get install -y -qq --no-install-recommends $$missing >/dev/null 2>&1 || \
	    { apt-get update -qq >/dev/null && apt-get install -y -qq --no-install-recommends $$missing >/dev/null; }; \
	else echo "note: Debian packages missing:" $$missing "(the GLSL tests will skip; as root, make test installs them)"; fi

test: $(STAMP) debs
	@$(COMPILE)
	$(PYTEST)

test-all: $(STAMP) debs
	@$(COMPILE)
	$(PYTEST) -m ''

clean:
	rm -rf $(VENV) out .pytest_cache .hypothesis
