"""The minimal case of the PoCL 3.0 crash (pip `pocl-binary-distribution`): a kernel whose
private array lives across its loops, launched with a work-group of L work-items, dies by
SIGSEGV once L x the array's bytes passes the worker thread's stack (8 MiB, glibc's
default from RLIMIT_STACK); `ulimit -s 65536` moves the limit.  Each case runs in a child.

    python experiments/pocl_stack.py            # table: doubles per work-item x local size
    (ulimit -s 65536; python experiments/pocl_stack.py)

Measured (pip PoCL 3.0-rc2, 8 MiB stack): 900 x 1024 (7.0 MiB) runs, 1024 x 1024 (8 MiB)
segfaults; with a 64 MiB stack 4096 x 1024 (32 MiB) runs.  lrt_cl therefore asks CPU
devices for groups of at most lrt_cl.opencl.devices.GROUP_ITEMS work-items.
"""
import subprocess
import sys

KERNEL = """
kernel void k(global double *out) {{
    size_t i = get_global_id(0);
    double a[{priv}];
    for (int j = 0; j < {priv}; ++j) a[j] = out[i] + j;
    double s = 0;
    for (int j = 0; j < {priv}; ++j) s += a[({priv} - 1 - j) ^ (int)(i & 1)];
    out[i] = s;
}}"""

CHILD = """
import sys, pyopencl as cl
priv, local = int(sys.argv[1]), int(sys.argv[2])
ctx = cl.Context([cl.get_platforms()[int(sys.argv[3])].get_devices()[0]])
q = cl.CommandQueue(ctx)
prg = cl.Program(ctx, sys.argv[4].format(priv=priv)).build()
buf = cl.Buffer(ctx, cl.mem_flags.READ_WRITE, 8 * local * 4)
prg.k(q, (local * 4,), (local,), buf)
q.finish()
"""


def main(platform: int = 0):
    print(f"{'doubles':>8s} {'local':>6s} {'MiB/group':>9s}  result")
    for priv, local in ((256, 1024), (512, 1024), (900, 1024), (1024, 1024), (2048, 1024), (1024, 4096),
                        (1024, 64)):
        rc = subprocess.run([sys.executable, "-c", CHILD, str(priv), str(local), str(platform), KERNEL]).returncode
        print(f"{priv:8d} {local:6d} {priv * 8 * local / 2**20:9.1f}  "
              f"{'runs' if rc == 0 else f'exit {rc}' + (' (SIGSEGV)' if rc == -11 else '')}", flush=True)


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 0)
