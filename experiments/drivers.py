"""The driver matrix of docs/stability.md ("Drivers"): for each OpenCL implementation and CPU
target, the width the width probe chooses for each wide program (lrt_cl/opencl/probe.py), what each
width gave, the probe's wall time, and the steps/s of the default layout at the chosen width.

A target is an environment for a child process: ``OCL_ICD_VENDORS`` picks the implementation
(Debian's PoCL, the pip PoCL alone, Oclgrind, Intel's CPU runtime), and Debian's PoCL 3.1 builds for another CPU
than the host's with ``POCL_LLVM_CPU_NAME`` and ``POCL_KERNELLIB_NAME`` (the pip PoCL 3.0 has
no such switch).  Every target probes into a cache of its own (cold verdicts; the driver's
own binary cache is left as it is).

    python experiments/drivers.py [--targets debian,debian-sse2,pip] [--programs ...] [--out drivers.json]
"""
import argparse
import glob
import json
import os
import subprocess
import sys
import tempfile

import pyopencl

from lrt_cl.opencl.icd import BUNDLED, library_path, single_platform_env

PIP_ICD = (glob.glob(os.path.join(os.path.dirname(pyopencl.__file__), ".libs", "pocl.icd")) or [None])[0]


def _vendors(*icds) -> str:
    """A folder of .icd files naming these ICD libraries or files."""
    folder = tempfile.mkdtemp(prefix="lrt_cl_icd.")
    for i, icd in enumerate(icds):
        lib = open(icd).read().strip() if icd.endswith(".icd") else icd
        with open(os.path.join(folder, f"{i}.icd"), "w") as f:
            f.write(lib + "\n")
    return folder


#: per target: its ICD, its environment, and the text its platform's name and version hold (the
#: child takes that platform's device: pyopencl's loader adds the pip PoCL beside any ICD)
TARGETS = {
    "debian": dict(icd="/etc/OpenCL/vendors/pocl.icd", env={}, platform="PoCL 3.1"),
    "debian-avx": dict(icd="/etc/OpenCL/vendors/pocl.icd", platform="PoCL 3.1",
                       env={"POCL_LLVM_CPU_NAME": "sandybridge", "POCL_KERNELLIB_NAME": "avx"}),
    "debian-sse2": dict(icd="/etc/OpenCL/vendors/pocl.icd", platform="PoCL 3.1",
                        env={"POCL_LLVM_CPU_NAME": "x86-64", "POCL_KERNELLIB_NAME": "sse2"}),
    "pip": dict(icd=PIP_ICD, env={}, platform="PoCL 3.0"),
    "oclgrind": dict(icd="/usr/lib/oclgrind/liboclgrind-rt-icd.so", env={}, platform="Oclgrind"),
    # Intel's CPU runtime from PyPI (the intel extra)
    "intel": dict(icd=library_path(BUNDLED[0]), env={}, platform=BUNDLED[0].platform),
}
PROGRAMS = ("reference:f32", "reference:f64", "quadrature:f64", "metropolis:f64", "full:f64", "metropolis-T1:f64",
            "metropolis:f32", "full:f32", "metropolis-T1:f32")

CHILD = r"""
import json, sys, time
from lrt_cl.core.variants import StepBuild, get_variant
from lrt_cl.opencl import probe as probe_engine
from lrt_cl.opencl.devices import list_devices
from lrt_cl.programs.layout import chains_program
from lrt_cl.study.bench import run_bench
info, dev = next((i, d) for i, d in list_devices() if sys.argv[3] in f"{i.platform} {i.platform_version}")
rows = []
for spec in sys.argv[1].split(","):
    name, precision = spec.split(":")
    prog = (probe_engine.Program(name, precision) if name in ("reference", "quadrature")
            else chains_program(StepBuild(get_variant(name), precision)))
    t = time.perf_counter()
    v = probe_engine.probe(dev, prog)
    row = dict(device=info.label, program=prog.label(), width=v.width, tried=v.tried,
               probe_s=time.perf_counter() - t)
    if prog.family == "chains" and v.runs and sys.argv[2] != "0":
        b = run_bench(variants=[name], precisions=(precision,), chains=16384, steps=int(sys.argv[2]), repeats=3,
                      layouts=("auto",), emit=lambda r: None, numpy_peer=False, jax_peer=False,
                      devices=[info.spec])
        row["steps_per_s"] = b[0]["steps_per_s"]
    print(json.dumps(row), flush=True)
"""


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--targets", default="debian,debian-avx,debian-sse2,pip,intel")
    ap.add_argument("--programs", default=",".join(PROGRAMS))
    ap.add_argument("--bench-steps", type=int, default=20, help="steps per timed batch (0: no bench)")
    ap.add_argument("--out", default=None)
    a = ap.parse_args()
    results = {}
    for target in a.targets.split(","):
        t = TARGETS[target]
        cache = tempfile.mkdtemp(prefix=f"lrt_cl_drivers_{target}.")
        if t["icd"] is None:
            print(f"{target}: not installed", flush=True)
            continue
        # the target's implementation first among the platforms: one .icd file, no bundled runtime
        icd_file = os.path.join(_vendors(t["icd"]), "0.icd")
        env = dict(single_platform_env(icd_file), LRT_CL_CACHE=cache,
                   LRT_CL_WIDTHS=os.path.join(cache, "widths.json"), **t["env"])
        proc = subprocess.run([sys.executable, "-c", CHILD, a.programs, str(a.bench_steps), t["platform"]], env=env,
                              capture_output=True, text=True)
        rows = [json.loads(x) for x in proc.stdout.splitlines() if x.startswith("{")]
        results[target] = dict(rows=rows, rc=proc.returncode, tail=proc.stderr.strip().splitlines()[-3:])
        for r in rows:
            widths = "  ".join(f"{w}: " + (f"{x['seconds'] * 1e3:.2f} ms" if x["ok"] else x["reason"][:60])
                               for w, x in r["tried"].items())
            rate = f"  {r['steps_per_s']:.3g} steps/s" if "steps_per_s" in r else ""
            print(f"{target:12s} {r['device'][:48]:48s} {r['program']:28s} width {r['width']:2d}  "
                  f"probe {r['probe_s']:5.1f} s{rate}  [{widths}]", flush=True)
        if proc.returncode:
            print(f"{target}: exit {proc.returncode}: {' | '.join(results[target]['tail'])}", flush=True)
    if a.out:
        with open(a.out, "w") as f:
            json.dump(results, f, indent=1)


if __name__ == "__main__":
    main()
