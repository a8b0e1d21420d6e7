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
#define RL(x) ((double)(x))
#define REAL_TINY 1e-300
#else
typedef float real_t;
#define RL(x) ((float)(x))
#define REAL_TINY 1e-37f
#endif

#define PI_R RL(3.14159265358979323846)

/* Every helper is forced inline: PoCL vectorises a kernel across work-items
 * only when no call that returns a struct (or is not inlined) remains. */
#define LRT_FN static inline __attribute__((always_inline))

/* NaN / infinity tests in plain comparisons: PoCL's isnan/isfinite are calls
 * that its vectoriser cannot widen in every context. */
#define IS_NAN(x) ((x) != (x))
#define IS_FINITE(x) (fabs(x) < RL(INFINITY))

/* 3-vectors as structs of scalars, not OpenCL's double3/float3: PoCL
 * vectorises across work-items only after scalarising, and measured 4x
 * slower on code written with the built-in 3-vector types. */
typedef struct { real_t x, y, z; } vec3;

LRT_FN vec3 v3(real_t x, real_t y, real_t z) { vec3 r = {x, y, z}; return r; }
LRT_FN vec3 v3_add(vec3 a, vec3 b) { return v3(a.x + b.x, a.y + b.y, a.z + b.z); }
LRT_FN vec3 v3_sub(vec3 a, vec3 b) { return v3(a.x - b.x, a.y - b.y, a.z - b.z); }
LRT_FN vec3 v3_scale(vec3 a, real_t s) { return v3(a.x * s, a.y * s, a.z * s); }
LRT_FN vec3 v3_neg(vec3 a) { return v3(-a.x, -a.y, -a.z); }
/* s a + b */
LRT_FN vec3 v3_axpy(real_t s, vec3 a, vec3 b) { return v3(s * a.x + b.x, s * a.y + b.y, s * a.z + b.z); }
/* a A + b B + c C */
LRT_FN vec3 v3_comb(real_t a, vec3 A, real_t b, vec3 B, real_t c, vec3 C)
{
    return v3(a * A.x + b * B.x + c * C.x, a * A.y + b * B.y + c * C.y, a * A.z + b * B.z + c * C.z);
}
LRT_FN real_t v3_dot(vec3 a, vec3 b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
LRT_FN real_t v3_norm(vec3 a) { return sqrt(v3_dot(a, a)); }
LRT_FN vec3 v3_unit(vec3 a) { return v3_scale(a, RL(1.0) / v3_norm(a)); }

#endif
