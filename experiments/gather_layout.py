"""Microbenchmark behind docs/performance.md's "what bounds accept_proposals": the
accept kernel's data movement alone (18 state fields and 13 proposal fields gathered,
17 scattered, 16 lanes lane by lane as kernels/lib/real.h does) for the chains of a compact
list at valid rates 0.29, 0.58 and 1 among 16384, in structure of arrays (the
project's layout, field * n + chain) and array of structures (chain * fields + field),
against as many consecutive chains.  Per case the least of 30 launches.

    python experiments/gather_layout.py
"""
import numpy as np
import pyopencl as cl
import pyopencl.array as cla

from lrt_cl.programs.device_choice import get_queue

q = get_queue()
prof = cl.CommandQueue(q.context, q.device, properties=cl.command_queue_properties.PROFILING_ENABLE)
NS, NP, NR, NW = 24, 14, 18, 17    # state fields, proposal fields, state fields read, written
NPR = 13                           # proposal fields read
src = r'''
#pragma OPENCL EXTENSION cl_khr_fp64 : enable
typedef REAL16 R; typedef int16 I;
#define L8(F, p, i) F(p,i,0),F(p,i,1),F(p,i,2),F(p,i,3),F(p,i,4),F(p,i,5),F(p,i,6),F(p,i,7)
#define L16(F, p, i) L8(F,p,i),F(p,i,8),F(p,i,9),F(p,i,a),F(p,i,b),F(p,i,c),F(p,i,d),F(p,i,e),F(p,i,f)
#define LD(p, i, l) (p)[(i).s##l]
#define ST(p, i, l) ((p)[(i).s##l] = v_.s##l)
#define GATHER(p, i) ((R)(L16(LD, p, i)))
#define SCATTER(p, i, v) do { R v_ = (v); L16(ST, p, i); } while (0)
kernel void touch(uint n, global REAL *state, global const REAL *prop, global const int *order, global const uint *count)
{
    uint blocks = (count[0] + 15) / 16, items = get_global_size(0), per = (blocks + items - 1) / items;
    uint first = min(blocks, (uint)get_global_id(0) * per), end = min(blocks, first + per);
    for (uint k = first; k < end; ++k) {
        I c = vload16(k, order);
        R acc = (R)(0);
#if AOS
        I cs = c * NS, cp = c * NP;
#pragma unroll
        for (int f = 0; f < NR; ++f) acc += GATHER(state + f, cs);
#pragma unroll
        for (int f = 0; f < NPR; ++f) acc = acc * (REAL)0.5 + GATHER(prop + f, cp);
#pragma unroll
        for (int f = 0; f < NW; ++f) SCATTER(state + f, cs, acc + (REAL)f);
#else
#pragma unroll
        for (int f = 0; f < NR; ++f) acc += GATHER(state + (size_t)f * n, c);
#pragma unroll
        for (int f = 0; f < NPR; ++f) acc = acc * (REAL)0.5 + GATHER(prop + (size_t)f * n, c);
#pragma unroll
        for (int f = 0; f < NW; ++f) SCATTER(state + (size_t)f * n, c, acc + (REAL)f);
#endif
    }
}
'''
n = 16384
rng = np.random.default_rng(1)
for real in ("double", "float"):
    dt = np.float64 if real == "double" else np.float32
    kernels = {aos: cl.Program(q.context, src).build(options=[f"-DREAL={real}", f"-DREAL16={real}16", f"-DAOS={aos}",
             f"-DNS={NS}", f"-DNP={NP}", f"-DNR={NR}", f"-DNW={NW}", f"-DNPR={NPR}"]).touch for aos in (0, 1)}
    for p in (0.29, 0.58, 1.0):
        valid = np.flatnonzero(rng.random(n) < p).astype(np.int32)
        cnt = len(valid)
        order = np.empty(n, np.int32); order[:cnt] = valid; order[cnt:] = valid[-1]
        d_state = cla.to_device(prof, rng.random(NS * n).astype(dt)); d_prop = cla.to_device(prof, rng.random(NP * n).astype(dt))
        d_order = cla.to_device(prof, order); d_cnt = cla.to_device(prof, np.array([cnt], np.uint32))
        # dense-prefix: the same count of chains, the first ones (what the ideal would touch)
        d_dense = cla.to_device(prof, np.arange(n, dtype=np.int32))
        res = {}
        for r in range(30):
            for aos in (0, 1):
                for name, o in (("sparse", d_order), ("dense-prefix", d_dense)):
                    ev = kernels[aos](prof, (16,), (1,), np.uint32(n), d_state.data, d_prop.data, o.data, d_cnt.data)
                    ev.wait()
                    key = ("AoS" if aos else "SoA", name)
                    res[key] = min(res.get(key, 1e9), (ev.profile.end - ev.profile.start) * 1e-6)
        print(real, f"valid {p}:", ", ".join(f"{k[0]} {k[1]} {v:.3f} ms" for k, v in res.items()), flush=True)
