# The two commands of the README: `make demo` and `make test`.  Each does all
# set-up on a fresh machine (virtual environment, install, PoCL) first.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
SOURCES := pyproject.toml $(wildcard lrt_cl/*.py kernels/*.cl kernels/*.h)
# Debian's PoCL (pocl-opencl-icd, 3.1) beside the pip build (3.0): measured faster
# and the default device where present (docs/performance.md, "PoCL builds").
# make installs it where it can (root, apt-get); SYSTEM_POCL=0 turns that off.  A failed
# install is tried once: its log stays in $(APT_FAILED) until removed.
SYSTEM_POCL ?= 1
APT_FAILED := .system-pocl-failed.log

.PHONY: demo test test-full bench clean system-pocl

$(STAMP): $(SOURCES)
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet ".[pocl,test,distributed,peers]"
	touch $(STAMP)

# Says what it did; never fails the build (the pip PoCL is always there).
system-pocl:
	@case "$(SYSTEM_POCL)" in 0|no|false|off) skip=1;; *) skip=0;; esac; \
	if [ $$skip = 1 ]; then \
	  echo "make: SYSTEM_POCL=$(SYSTEM_POCL): not installing Debian's PoCL; using what is installed"; \
	elif dpkg-query -W -f='$${Status}' pocl-opencl-icd 2>/dev/null | grep -q "ok installed"; then \
	  echo "make: Debian's PoCL (pocl-opencl-icd) is installed"; \
	elif [ -f $(APT_FAILED) ]; then \
	  echo "make: an earlier apt-get install pocl-opencl-icd failed ($(APT_FAILED)); using the pip PoCL only (remove the file to retry)"; \
	elif [ "$$(id -u)" != 0 ] || ! command -v apt-get >/dev/null 2>&1; then \
	  echo "make: not root or no apt-get: using the pip PoCL only (Debian's pocl-opencl-icd is faster; SYSTEM_POCL=0 silences this)"; \
	else \
	  echo "make: installing Debian's PoCL (apt-get install pocl-opencl-icd; SYSTEM_POCL=0 turns this off)"; \
	  log=$$(mktemp); \
	  if DEBIAN_FRONTEND=noninteractive apt-get install -y -q pocl-opencl-icd >$$log 2>&1 || \
	     { DEBIAN_FRONTEND=noninteractive apt-get update -q >>$$log 2>&1 && \
	       DEBIAN_FRONTEND=noninteractive apt-get install -y -q pocl-opencl-icd >>$$log 2>&1; }; then \
	    echo "make: installed pocl-opencl-icd"; rm -f $$log; \
	  else \
	    mv $$log $(APT_FAILED); \
	    echo "make: apt-get failed (log: $(APT_FAILED)); using the pip PoCL only"; \
	  fi; \
	fi

demo: system-pocl $(STAMP)
	$(VENV)/bin/lrt-cl demo --out results/demo

test: system-pocl $(STAMP)
	$(PY) -m pytest -q -ra -n auto --maxprocesses 4

test-full: system-pocl $(STAMP)
	LRT_CL_FULL=1 $(PY) -m pytest -q -ra -n auto --maxprocesses 4

bench: $(STAMP)
	$(PY) experiments/bench_reference.py

clean:
	rm -rf $(VENV) build *.egg-info
