/* constraints.h - how many constraints a path has (path.cl computes them,
 * precond.cl differentiates them). */
#ifndef LRT_CONSTRAINTS_H
#define LRT_CONSTRAINTS_H

/* Constraint form (method.md 6): vector (7 components, default) or the
 * preprint's scalar lobe angles (4 components, with a cone point at 0). */
#if LRT_SCALAR_CONSTRAINTS
#define N_CONSTRAINTS 4
#else
#define N_CONSTRAINTS 7
#endif

#endif
