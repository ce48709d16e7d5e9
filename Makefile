# `make demo` and `make test` do all the set-up on a fresh machine: they create or refresh
# .venv, install the package with what it needs (PoCL included), then run.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed

.PHONY: venv test test-slow demo bench clean system-pocl

$(STAMP): pyproject.toml setup.py Makefile
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -e ".[all]"
	@# byte-compiled once, as pip does for a regular install: where PYTHONDONTWRITEBYTECODE
	@# is set, every command would otherwise compile the package anew (~0.1 s a start)
	@$(PY) -m compileall -q gpudist > /dev/null
	@$(PY) -m gpudist devices --check > /dev/null; rc=$$?; \
	if [ $$rc = 1 ]; then $(MAKE) --no-print-directory system-pocl; elif [ $$rc != 0 ]; then exit $$rc; fi
	@touch $(STAMP)

# The PoCL of the pyopencl wheel carries LLVM 14, which does not know recent CPUs (AMD family
# 26: every build fails with "unknown target CPU 'generic'"); the system's PoCL (Debian's
# targets a named kernel-library CPU) then serves, installed here where apt-get may run
# (as root, or through sudo without a password).
APT := env DEBIAN_FRONTEND=noninteractive apt-get -y -q
system-pocl:
	@echo "no OpenCL device here runs gpudist's kernels (see above); installing the system's PoCL (pocl-opencl-icd)"
	@SUDO=; [ "$$(id -u)" = 0 ] || SUDO="sudo -n"; \
	command -v apt-get > /dev/null || { echo "no apt-get here: install PoCL for this system (https://portablecl.org), then make again" >&2; exit 1; }; \
	{ $$SUDO $(APT) install pocl-opencl-icd > /dev/null 2>&1 || \
	  { $$SUDO $(APT) update > /dev/null && $$SUDO $(APT) install pocl-opencl-icd > /dev/null; }; } || \
	{ echo "could not install pocl-opencl-icd (it needs root): run 'sudo apt-get install pocl-opencl-icd', then make again" >&2; exit 1; }
	$(PY) -m gpudist devices --check

venv: $(STAMP)

# the quick suite (a few minutes on 2 cores); test-slow runs the rest (real photos and video,
# wheel builds, signals); CI runs both
test: $(STAMP)
	$(PY) -m pytest -q -m "not slow" tests

test-slow: $(STAMP)
	$(PY) -m pytest -q -m slow tests

demo: $(STAMP)
	$(PY) -m gpudist.demo

bench: $(STAMP)
	$(PY) bench/bench_undistort.py

clean:
	rm -rf $(VENV) out build dist *.egg-info
