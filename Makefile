# The two commands of the README: `make demo` and `make test`.  Each does all
# set-up on a fresh machine (virtual environment, install, PoCL) first.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
SOURCES := pyproject.toml $(wildcard lrt_cl/*.py lrt_cl/*/*.py kernels/*/*.cl kernels/*/*.h)
# Debian's PoCL (pocl-opencl-icd, 3.1) beside the pip build (3.0): measured faster
# (docs/performance.md, "PoCL builds"; the default device is the fastest measured); and Oclgrind,
# the OpenCL simulator under which make test checks the GPU path (tests/test_oclgrind.py;
# never a default device).  make installs both where it can (root, apt-get); SYSTEM_POCL=0
# turns that off.  A failed install is tried once: its log stays in $(APT_FAILED) until removed.
SYSTEM_POCL ?= 1
SYSTEM_PACKAGES := pocl-opencl-icd oclgrind
APT_FAILED := .system-pocl-failed.log

.PHONY: demo test test-full lint bench clean system-pocl gpu-kit

$(STAMP): $(SOURCES)
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	# setuptools never prunes build/: a module or kernel that moved would ship from there too
	rm -rf build lrt_cl.egg-info
	$(PY) -m pip install --quiet ".[pocl,intel,test,distributed,peers,lint]"
	touch $(STAMP)

# Says what it did; never fails the build (the pip PoCL is always there).
system-pocl:
	@case "$(SYSTEM_POCL)" in 0|no|false|off) skip=1;; *) skip=0;; esac; \
	missing=""; for p in $(SYSTEM_PACKAGES); do \
	  dpkg-query -W -f='$${Status}' $$p 2>/dev/null | grep -q "ok installed" || missing="$$missing $$p"; \
	done; \
	if [ $$skip = 1 ]; then \
	  echo "make: SYSTEM_POCL=$(SYSTEM_POCL): not installing$$missing; using what is installed"; \
	elif [ -z "$$missing" ]; then \
	  echo "make: Debian's PoCL and Oclgrind ($(SYSTEM_PACKAGES)) are installed"; \
	elif [ -f $(APT_FAILED) ]; then \
	  echo "make: an earlier apt-get install of$$missing failed ($(APT_FAILED)); using what is installed (remove the file to retry)"; \
	elif [ "$$(id -u)" != 0 ] || ! command -v apt-get >/dev/null 2>&1; then \
	  echo "make: not root or no apt-get: not installing$$missing (Debian's PoCL is faster, Oclgrind checks the GPU path; SYSTEM_POCL=0 silences this)"; \
	else \
	  echo "make: installing$$missing (apt-get, one package at a time; SYSTEM_POCL=0 turns this off)"; \
	  for p in $$missing; do \
	    log=$$(mktemp); \
	    if DEBIAN_FRONTEND=noninteractive apt-get install -y -q $$p >$$log 2>&1 || \
	       { DEBIAN_FRONTEND=noninteractive apt-get update -q >>$$log 2>&1 && \
	         DEBIAN_FRONTEND=noninteractive apt-get install -y -q $$p >>$$log 2>&1; }; then \
	      echo "make: installed $$p"; rm -f $$log; \
	    else \
	      cat $$log >> $(APT_FAILED); rm -f $$log; \
	      echo "make: apt-get install $$p failed (log: $(APT_FAILED)); going on without it"; \
	    fi; \
	  done; \
	fi

demo: system-pocl $(STAMP)
	$(VENV)/bin/lrt-cl demo --out results/demo

# ruff (pyflakes, pycodestyle, isort, bugbear, numpy, pyupgrade) on the package, pyflakes on the
# tests and experiments, mypy on the package; the per-line suppressions are listed in docs/usage.md
lint: $(STAMP)
	$(VENV)/bin/ruff check lrt_cl
	$(VENV)/bin/ruff check --select F tests experiments
	$(VENV)/bin/mypy

test: system-pocl $(STAMP)
	$(PY) -m pytest -q -ra -n auto --maxprocesses 4 --durations=25

test-full: system-pocl $(STAMP)
	LRT_CL_FULL=1 $(PY) -m pytest -q -ra -n auto --maxprocesses 4 --durations=25

bench: $(STAMP)
	$(PY) experiments/bench_reference.py

# The wheels experiments/gpu_check.sh adds on a GPU machine without network (docs/usage.md, "A real
# GPU"): pyopencl and what it needs beyond numpy, for that machine's Python (GPU_PYTHON).
GPU_PYTHON ?= 3.12
gpu-kit:
	rm -rf gpu-kit && mkdir -p gpu-kit
	$(PYTHON) -m pip download --quiet --no-deps --only-binary=:all: --python-version $(GPU_PYTHON) \
	  --implementation cp --platform manylinux_2_28_x86_64 --platform manylinux_2_27_x86_64 \
	  --platform manylinux_2_17_x86_64 --platform manylinux2014_x86_64 -d gpu-kit \
	  pyopencl pytools platformdirs siphash24 typing_extensions
	ls gpu-kit

clean:
	rm -rf $(VENV) build *.egg-info
