# The two commands of the README: `make demo` and `make test`.  Each does all
# set-up on a fresh machine (virtual environment, install, PoCL) first.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
SOURCES := pyproject.toml $(wildcard lrt_cl/*.py kernels/*.cl kernels/*.h)
# Debian's PoCL (pocl-opencl-icd, 3.1) beside the pip build (3.0): measured faster
# and the default device where present (docs/performance.md, "PoCL builds").
# make installs it where it can (root, apt-get); SYSTEM_POCL=0 turns that off.
SYSTEM_POCL ?= 1

.PHONY: demo test test-full bench clean system-pocl

$(STAMP): $(SOURCES)
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet ".[pocl,test,distributed]"
	touch $(STAMP)

# Says what it did; never fails the build (the pip PoCL is always there).
system-pocl:
	@if [ "$(SYSTEM_POCL)" = 0 ]; then \
	  echo "make: SYSTEM_POCL=0: not installing Debian's PoCL; using what is installed"; \
	elif dpkg-query -W -f='$${Status}' pocl-opencl-icd 2>/dev/null | grep -q "ok installed"; then \
	  echo "make: Debian's PoCL (pocl-opencl-icd) is installed"; \
	elif [ "$$(id -u)" != 0 ] || ! command -v apt-get >/dev/null 2>&1; then \
	  echo "make: not root or no apt-get: using the pip PoCL only (Debian's pocl-opencl-icd is faster; SYSTEM_POCL=0 silences this)"; \
	else \
	  echo "make: installing Debian's PoCL (apt-get install pocl-opencl-icd; SYSTEM_POCL=0 turns this off)"; \
	  if DEBIAN_FRONTEND=noninteractive apt-get install -y -q pocl-opencl-icd >/tmp/lrt_cl-apt.log 2>&1 || \
	     { DEBIAN_FRONTEND=noninteractive apt-get update -q >>/tmp/lrt_cl-apt.log 2>&1 && \
	       DEBIAN_FRONTEND=noninteractive apt-get install -y -q pocl-opencl-icd >>/tmp/lrt_cl-apt.log 2>&1; }; then \
	    echo "make: installed pocl-opencl-icd"; \
	  else \
	    echo "make: apt-get failed (log: /tmp/lrt_cl-apt.log); using the pip PoCL only"; \
	  fi; \
	fi

demo: system-pocl $(STAMP)
	$(VENV)/bin/lrt-cl demo --out results/demo

test: system-pocl $(STAMP)
	$(PY) -m pytest -q -ra

test-full: system-pocl $(STAMP)
	LRT_CL_FULL=1 $(PY) -m pytest -q -ra

bench: $(STAMP)
	$(PY) experiments/bench_reference.py

clean:
	rm -rf $(VENV) build *.egg-info
