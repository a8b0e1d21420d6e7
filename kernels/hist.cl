/* hist.cl - the histograms of the arrival angle (method.md 3): after every step
 * (any layout) the bin of each chain's current state is counted in its group's
 * row.  A program of its own, the same for every variant.
 */
#include "real.h"

/* Every step counts the current state of each chain in the histogram of its
 * group (chain i is in group i % n_groups), in a kernel of its own, so that the
 * step kernels hold no atomic and can be vectorised.  Two forms, the same counts:
 * count_bins, one atomic increment per chain (GPUs), and count_groups, one
 * work-item per group that owns its histogram row and needs no atomic (CPUs:
 * the atomics of count_bins cost ~4x more there, their histogram rows
 * bouncing between the cores; docs/performance.md).  bin holds `rows` rows of
 * n bins (one per step of a walk_steps launch, walk.cl; else one): count_bins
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
