/* divergence64.cl - the float64 program of a float32 step's divergence term
 * (chain/stencil.h, LRT_DIV_F64), built with LRT_DOUBLE and LRT_STORE_FLOAT:
 * divergence_paths for the float32 split step's proposals, divergence_states
 * for its init_chains, on the float32 buffers (chain/stencil_kernels.h).
 */
#include "chain/stencil_kernels.h"
