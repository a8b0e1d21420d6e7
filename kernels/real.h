/* real.h - the floating-point type of a build.
 *
 * LRT_DOUBLE (build option, 0 or 1) selects float64 or float32 for every
 * quantity of the method.  RL(x) writes a literal in that precision, so a
 * float32 build never silently promotes to double.
 */
#ifndef LRT_REAL_H
#define LRT_REAL_H

#if LRT_DOUBLE
#pragma OPENCL EXTENSION cl_khr_fp64 : enable
typedef double real_t;
typedef double3 real3;
#define RL(x) ((double)(x))
#define REAL_TINY 1e-300
#else
typedef float real_t;
typedef float3 real3;
#define RL(x) ((float)(x))
#define REAL_TINY 1e-37f
#endif

#define PI_R RL(3.14159265358979323846)

inline real_t dot3(real3 a, real3 b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
inline real_t norm3(real3 a) { return sqrt(dot3(a, a)); }
inline real3 unit3(real3 a) { return a / norm3(a); }

#endif
