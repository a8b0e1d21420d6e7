"""lrt-cl devices: the OpenCL devices, the default one and why; --check runs every case."""
from __future__ import annotations

import sys

from lrt_cl.core.errors import UsageError
from lrt_cl.core.precision import PRECISIONS
from lrt_cl.core.variants import VARIANT_NAMES
from lrt_cl.mcmc.run_config import DEFAULT_CHAINS
from lrt_cl.opencl.devices import list_devices
from lrt_cl.opencl.probe import cache_file, forget
from lrt_cl.programs.device_choice import device_table, find_device
from lrt_cl.study.device_check import check_case


def main(a) -> int:
    if a.recheck:
        named = None if a.device is None else find_device(a.device)
        for info, dev in list_devices():
            if named is None or dev.int_ptr == named.int_ptr:
                print(f"{info.spec} ({info.label}): {forget(dev)} cached width verdicts dropped from {cache_file()}")
    print(device_table())
    if not a.check:
        if (a.device and not a.recheck) or a.chains:
            raise UsageError("--device goes with --check or --recheck, --chains with --check")
        return 0
    chains = a.chains or DEFAULT_CHAINS
    named = None if a.device is None else find_device(a.device)
    devices = [i for i, d in list_devices() if named is None or d.int_ptr == named.int_ptr]
    print(f"\n{'device':6s} {'variant':14s} {'prec':4s} {'result':8s} {'case':>7s}  steps/s by layout "
          f"({chains} chains; case: the child's wall time, kernel builds included)")
    failed = 0
    for info in devices:
        for prec in PRECISIONS if info.fp64 else ("f32",):
            for name in VARIANT_NAMES:
                r = check_case(info.spec, name, prec, chains)
                rates = "  ".join(f"{row['layout']}" + (f" (width {row['width']})" if row.get("width", 1) > 1 else "")
                                  + f" {row['steps_per_s']:.3g}" for row in r["rows"])
                print(f"{info.spec:6s} {name:14s} {prec:4s} {'runs' if r['ok'] else 'FAILS':8s} "
                      f"{r.get('seconds', float('nan')):5.1f} s  {rates}"
                      + (f"  ({r['reason']})" if r["reason"] else ""), flush=True)
                failed += not r["ok"]
    if failed:
        print(f"lrt-cl: {failed} cases failed", file=sys.stderr)
        return 1
    return 0
