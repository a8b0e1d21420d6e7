/* entry/paths.cl - batch evaluation of paths, the host's window on model/path.h
 * (used by the tests against the numpy twin, and by stability checks). */
#include "model/path.h"

/* states: n x 6 (v1, w); constraints: n x N_CONSTRAINTS. */
kernel void eval_paths(__constant cell_t *scene_cell, global const real_t *states, global int *valid, global real_t *log_i,
                       global real_t *cos_alpha, global int *bin, global real_t *constraints)
{
    size_t i = get_global_id(0);
    const cell_t cell = *scene_cell;
    vec3 v1, w;
    state_row(states, i, &v1, &w);
    path_t P = eval_path(&cell, v1, w);
    valid[i] = P.valid;
    log_i[i] = P.log_i;
    cos_alpha[i] = P.cos_alpha;
    bin[i] = alpha_bin(P.cos_alpha);
    /* explicit stores, not a loop over P.c (vectoriser rule V1) */
    global real_t *c = constraints + N_CONSTRAINTS * i;
    c[0] = P.c[0]; c[1] = P.c[1]; c[2] = P.c[2]; c[3] = P.c[3];
#if N_CONSTRAINTS == 7
    c[4] = P.c[4]; c[5] = P.c[5]; c[6] = P.c[6];
#endif
}

/* The chart round trip u -> X(u) -> u, in the chart of each state (tests). */
kernel void chart_roundtrip(global const real_t *states, global const real_t *u_in, global real_t *u_out,
                            global real_t *mapped)
{
    size_t i = get_global_id(0);
    global const real_t *u = u_in + 4 * i;
    vec3 v1, w;
    state_row(states, i, &v1, &w);
    chart_t ch = chart_at(v1, w);
    vec3 v1m, wm;
    chart_map(&ch, u[0], u[1], u[2], u[3], &v1m, &wm);
    real_t back[4];
    chart_inverse(&ch, v1m, wm, back);
    u_out[4 * i] = back[0]; u_out[4 * i + 1] = back[1]; u_out[4 * i + 2] = back[2]; u_out[4 * i + 3] = back[3];
    global real_t *m = mapped + 6 * i;
    m[0] = v1m.x; m[1] = v1m.y; m[2] = v1m.z; m[3] = wm.x; m[4] = wm.y; m[5] = wm.z;
}
