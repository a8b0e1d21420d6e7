#!/usr/bin/env bash
# One prepared command for a machine with an NVIDIA GPU and no network (docs/usage.md, "A real GPU").
#
#   here, with network:   make gpu-kit                  (the wheels pyopencl needs, into gpu-kit/)
#   there:                bash experiments/gpu_check.sh [OUT]
#
# Everything goes into OUT (default results/gpu-<time>): log.txt, devices.txt (lrt-cl devices
# --check), oracle.txt (the oracle tests on the GPU), bench.jsonl (lrt-cl bench --json, every
# variant, both precisions), environment.txt.  It uses the machine's Python with its numpy,
# matplotlib and pytest, and adds only the kit's wheels (pyopencl and what it needs), installed
# into OUT/site.  Where no OpenCL driver is registered it writes an ICD file of its own for the
# driver's libnvidia-opencl.so (OUT/vendors).  Each step has a time limit (120 + 200 + 120 s:
# under 8 minutes with the install).  With no NVIDIA driver it runs the same steps on whatever
# OpenCL device there is (the dry run of docs/usage.md).
set -uo pipefail
cd "$(dirname "$0")/.."
ROOT=$(pwd)
OUT=${1:-results/gpu-$(date +%Y%m%d-%H%M%S)}
mkdir -p "$OUT"
OUT=$(cd "$OUT" && pwd)
PY=${PYTHON:-python3}
exec > >(tee "$OUT/log.txt") 2>&1
start=$(date +%s)
step() { echo "== $(( $(date +%s) - start )) s: $*"; }

step "environment"
{ uname -a; $PY --version; nvidia-smi 2>&1 | head -15; } > "$OUT/environment.txt" 2>&1
cat "$OUT/environment.txt"

# 1. pyopencl: from the kit where the machine has none
if ! $PY -c "import pyopencl" 2>/dev/null; then
  if ! ls gpu-kit/*.whl >/dev/null 2>&1; then
    echo "gpu_check: pyopencl is not installed and gpu-kit/ has no wheels: run 'make gpu-kit' on a machine with network"
    exit 2
  fi
  step "installing gpu-kit/ into $OUT/site"
  $PY -m pip install -q --no-index --no-deps --no-compile --no-cache-dir --target "$OUT/site" gpu-kit/*.whl || exit 2
  export PYTHONPATH="$OUT/site${PYTHONPATH:+:$PYTHONPATH}"
fi
export PYTHONPATH="$ROOT${PYTHONPATH:+:$PYTHONPATH}"
export PYTHONUNBUFFERED=1
if ! $PY -c "import pyopencl, numpy, matplotlib, pytest" 2>"$OUT/import.txt"; then
  echo "gpu_check: the Python packages do not import:"; cat "$OUT/import.txt"; exit 2
fi
$PY -c "import numpy, pyopencl; print('numpy', numpy.__version__, 'pyopencl', pyopencl.VERSION_TEXT)" \
  | tee -a "$OUT/environment.txt"

# 2. the driver: an ICD file for libnvidia-opencl.so where the loader finds no platform
if ! $PY -c "import pyopencl as cl; cl.get_platforms()" >/dev/null 2>&1; then
  lib=""
  for d in /usr/local/nvidia/lib64 /usr/local/nvidia/lib /usr/lib/x86_64-linux-gnu /usr/lib64 /usr/lib; do
    for f in "$d"/libnvidia-opencl.so.1 "$d"/libnvidia-opencl.so; do
      [ -e "$f" ] && { lib=$f; break 2; }
    done
  done
  if [ -n "$lib" ]; then
    mkdir -p "$OUT/vendors"
    echo "$lib" > "$OUT/vendors/nvidia.icd"
    export OCL_ICD_VENDORS="$OUT/vendors"
    step "no OpenCL platform registered: $OUT/vendors/nvidia.icd names $lib"
  else
    step "no OpenCL platform registered and no libnvidia-opencl.so found"
  fi
fi

# 3. the devices, each case checked in children; the GPU is the default device where there is one
step "lrt-cl devices --check"
timeout 120 $PY -m lrt_cl.cli devices --check 2>&1 | tee "$OUT/devices.txt"
spec=$($PY - <<'EOF' 2>/dev/null
from lrt_cl.opencl.devices import list_devices
import pyopencl as cl
gpus = [i.spec for i, d in list_devices() if d.type & cl.device_type.GPU and "NVIDIA" in d.platform.name]
print(gpus[0] if gpus else "")
EOF
)
if [ -z "$spec" ]; then
  step "no NVIDIA GPU among the OpenCL devices: the dry run goes on with the default device"
  spec=$($PY -c "from lrt_cl.programs.device_choice import find_device; from lrt_cl.opencl.devices import list_devices; d = find_device(None); print(next(i.spec for i, x in list_devices() if x.int_ptr == d.int_ptr))")
fi
if [ -z "$spec" ]; then
  step "no OpenCL device at all: nothing to check"; exit 3
fi
echo "device: $spec" | tee -a "$OUT/environment.txt"

# 4. the oracle tests on that device
step "oracle tests on $spec"
LRT_CL_TEST_DEVICES="$spec" timeout 200 $PY -m pytest -q -ra -m oracle -p no:cacheprovider tests 2>&1 \
  | tee "$OUT/oracle.txt" | tail -15

# 5. every variant in both precisions
step "lrt-cl bench --json on $spec"
timeout 120 $PY -m lrt_cl.cli bench --json --device "$spec" --no-numpy --no-jax --chains 65536 --steps 10 \
  --repeats 3 --layouts auto,gpu > "$OUT/bench.jsonl" 2> "$OUT/bench.stderr"
$PY - "$OUT/bench.jsonl" <<'EOF'
import json, sys
for line in open(sys.argv[1]):
    r = json.loads(line)
    if "steps_per_s" in r and "variant" in r:
        print(f"{r['precision']} {r['variant']:<14} {r.get('layout', '')}/{r.get('width', '')} {r['steps_per_s']:.3g} steps/s")
EOF
step "done: $OUT"
