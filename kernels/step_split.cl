/* step_split.cl - the Markov step of mcmc_step (step.cl) in three kernels, so
 * that the stencil paths -- 8 per proposal, 72 with the divergence term, most
 * of the work -- run in a loop-free kernel that PoCL vectorises across
 * work-items (the fused step runs scalar, docs/performance.md):
 *
 *   propose_step   (chain)                 draw u, map it to X', the path at X'
 *                  in step.cl
 *   stencil_paths  (block of 16 chains     constraints (and ln I where the
 *                   x 8 stencil points)    gradient needs it) around X'
 *                  in stencil.cl
 *   accept_step    (block of 16 chains)    G, M, L, b, dt at X' from the stencil;
 *                  in accept.cl            the decision and the move
 *
 * propose_step is scalar code that PoCL vectorises across work-items, in the
 * program of step.cl; this file is the program of the other two, built as
 * width-generic vector code (real.h: LRT_WIDTH; 16 on CPUs, 1 on GPUs).
 *
 * Same random numbers, same formulas (precond_metric / precond_div_column /
 * precond_finish / decide_and_move are shared), same stencil points: the
 * chains follow the fused step (tests/test_chains.py compares them).
 */
#include "stencil.cl"
#include "accept.cl"
