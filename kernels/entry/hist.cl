/* entry/hist.cl - the histograms of the arrival angle (method.md 3, 4): after every
 * step (any layout) the bin of each chain's current state is counted in its
 * group's row, and, in the same pass, the step's expected-value weights
 * (chain/state.h) are added to its group's expected-value sums.  A program of its own,
 * the same for every variant.
 */
#include "lib/real.h"

/* Every step counts the current state of each chain in the histogram of its
 * group (chain i is in group i % n_groups), in a kernel of its own, so that the
 * step kernels hold no atomic and can be vectorised.  Two forms, the same counts:
 * count_bins, one atomic increment per chain (GPUs), and count_groups, one
 * work-item per group that owns its histogram row and needs no atomic (CPUs:
 * the atomics of count_bins cost ~4x more there, their histogram rows
 * bouncing between the cores; docs/performance.md).  bin holds `rows` rows of
 * n bins (one per step of a walk_steps launch, entry/walk.cl; else one): count_bins
 * is launched over (n, rows) work-items. */
kernel void count_bins(uint n, global const int *bin, global uint *hist, uint n_groups)
{
    uint i = get_global_id(0);
    if (i >= n) return;
    atomic_inc(&hist[(i % n_groups) * LRT_NBINS + bin[get_global_id(1) * n + i]]);
}

kernel void count_groups(uint n, global const int *bin, global uint *hist, uint n_groups, uint rows)
{
    uint g = get_global_id(0);
    if (g >= n_groups) return;
    global uint *row = hist + (size_t)g * LRT_NBINS;
    for (uint r = 0; r < rows; ++r) {
        global const int *step_bins = bin + (size_t)r * n;
        for (uint i = g; i < n; i += n_groups) row[step_bins[i]] += 1;
    }
}

/* With the expected-value histograms (chain/state.h): the same counts, and in the same
 * pass the steps' expected-value weights.  Since a step's two weights sum to
 * EV_UNIT, the expected row is EV_UNIT x the count row plus, for the steps whose
 * other bin has a weight w > 0, w at that bin and -w at the bin after the move:
 * two sums per group and bin, PLUS and MINUS, each 64 bits kept as two uints
 * (low word, high word) so that 32-bit atomics suffice on every device -- the add
 * whose low word wraps carries one into the high word.  A step with w = 0 (an
 * invalid proposal, a certain decision) adds only its count.  The host forms
 * EV_UNIT count + PLUS - MINUS (Chains.flush).  hist_ev holds per group
 * 2 LRT_NBINS (low, high) pairs: PLUS's bins, then MINUS's. */
#define EV_WEIGHT(e) ((uint)(e) & ((1u << EV_BIN_SHIFT) - 1u))
#define EV_OTHER_BIN(e) ((e) >> EV_BIN_SHIFT)
#define EV_PLUS(row, b) ((row) + 2 * (b))
#define EV_MINUS(row, b) ((row) + 2 * (LRT_NBINS + (b)))

static inline void add_units_atomic(global uint *sum, uint w)
{
    if (atomic_add(sum, w) > UINT_MAX - w) atomic_inc(sum + 1);
}

static inline void add_units(global uint *sum, uint w)
{
    uint lo = sum[0] + w;
    sum[1] += (lo < w);
    sum[0] = lo;
}

kernel void count_bins_expected(uint n, global const int *bin, global uint *hist, uint n_groups,
                                global const int *ev, global uint *hist_ev)
{
    uint i = get_global_id(0);
    if (i >= n) return;
    size_t at = get_global_id(1) * (size_t)n + i;
    int b = bin[at];
    atomic_inc(&hist[(i % n_groups) * LRT_NBINS + b]);
    int e = ev[at];
    uint w = EV_WEIGHT(e);
    if (w) {
        global uint *row = hist_ev + (size_t)(i % n_groups) * 4 * LRT_NBINS;
        add_units_atomic(EV_PLUS(row, EV_OTHER_BIN(e)), w);
        add_units_atomic(EV_MINUS(row, b), w);
    }
}

kernel void count_groups_expected(uint n, global const int *bin, global uint *hist, uint n_groups, uint rows,
                                  global const int *ev, global uint *hist_ev)
{
    uint g = get_global_id(0);
    if (g >= n_groups) return;
    global uint *row = hist + (size_t)g * LRT_NBINS;
    global uint *row_ev = hist_ev + (size_t)g * 4 * LRT_NBINS;
    for (uint r = 0; r < rows; ++r) {
        global const int *step_bins = bin + (size_t)r * n, *step_ev = ev + (size_t)r * n;
        for (uint i = g; i < n; i += n_groups) {
            int b = step_bins[i];
            row[b] += 1;
            int e = step_ev[i];
            uint w = EV_WEIGHT(e);
            if (w) {
                add_units(EV_PLUS(row_ev, EV_OTHER_BIN(e)), w);
                add_units(EV_MINUS(row_ev, b), w);
            }
        }
    }
}
