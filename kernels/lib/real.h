/* lib/real.h - the floating-point type of a build.
 *
 * LRT_DOUBLE (build option, 0 or 1) selects float64 or float32 for every
 * quantity of the method.  RL(x) writes a literal in that precision, so a
 * float32 build never silently promotes to double.
 */
#ifndef LRT_REAL_H
#define LRT_REAL_H

#ifndef LRT_WIDTH
#define LRT_WIDTH 1
#endif

#if LRT_DOUBLE
#pragma OPENCL EXTENSION cl_khr_fp64 : enable
typedef double scalar_t;
#define REAL_TINY 1e-300
#define REAL_MAX DBL_MAX
#else
typedef float scalar_t;
#define REAL_TINY 1e-37f
#define REAL_MAX FLT_MAX
#endif

/* LRT_WIDTH (build option) is the number of chains one work-item carries
 * through the width-generic code (model/chart.h, lib/linalg4.h, the assembly of the
 * preconditioner, chain/decide.h): 1 -- real_t is a scalar and PoCL vectorises
 * across work-items where it can; 8 or 16 -- real_t is double8 / double16 /
 * float8 / float16 and the code is vector code by construction (chain/stencil_kernels.h,
 * chain/accept.h: the split step's kernels where the device builds them right,
 * lrt_cl/opencl/probe.py; vectoriser rule V4 of
 * docs/performance.md).
 *
 *   real_t    one real per chain             scalar_t  one real
 *   mask_t    a comparison of real_t: 0 / 1 for width 1, 0 / -1 per lane else
 *   bits_t    the integer of real_t's size (fast_log's bit operations)
 *   index_t   int per chain (histogram bins); count_t uint per chain */
#if LRT_WIDTH == 1
#define VN(t) t                                 /* the scalar types and as_ casts */
#elif LRT_WIDTH == 8 || LRT_WIDTH == 16
#define LRT_CAT_(a, b) a##b
#define LRT_CAT(a, b) LRT_CAT_(a, b)
#define VN(t) LRT_CAT(t, LRT_WIDTH)             /* double -> double8, as_long -> as_long8, ... */
#else
#error "no vector type for this LRT_WIDTH (the host builds only lrt_cl.core.build_switches.WIDTHS)"
#endif
#if LRT_DOUBLE
typedef VN(double) real_t;
typedef VN(long) bits_t;
#define AS_BITS(x) VN(as_long)(x)
#define AS_REAL(x) VN(as_double)(x)
#else
typedef VN(float) real_t;
typedef VN(int) bits_t;
#define AS_BITS(x) VN(as_int)(x)
#define AS_REAL(x) VN(as_float)(x)
#endif
typedef VN(int) index_t;
typedef VN(uint) count_t;

/* A mask's true is 1 for width 1 and -1 per lane else; MASK01 is 1 where true,
 * 0 where false, in either width.  Conversions between widths of lanes are
 * builtins, of scalars casts. */
#define MASK01(m) ((m) & 1)
#if LRT_WIDTH == 1
typedef int mask_t;
#define MASK_TRUE 1
#define CONVERT_REAL(x) ((real_t)(x))
#define REAL_TO_INDEX(x) ((index_t)(x))
#define MASK_TO_INDEX(m) (m)
#define MASK_TO_COUNT(m) ((count_t)MASK01(m))
#else
#if LRT_DOUBLE
typedef VN(long) mask_t;
#define CONVERT_REAL(x) VN(convert_double)(x)
#define MASK_TO_INDEX(m) VN(convert_int)(m)
#else
typedef VN(int) mask_t;
#define CONVERT_REAL(x) VN(convert_float)(x)
#define MASK_TO_INDEX(m) (m)
#endif
#define MASK_TRUE ((mask_t)(-1))
#define REAL_TO_INDEX(x) VN(convert_int)(x)
#define MASK_TO_COUNT(m) VN(convert_uint)(MASK01(m))
#endif

/* Element k of a per-chain array p of reals, ints (bins) or uints (counters),
 * as an lvalue: chain k, or chains W k .. W k + W - 1 (W = LRT_WIDTH) as one
 * aligned vector access (the chain count is then a multiple of W, so each
 * field of a structure-of-arrays buffer starts W-element aligned; vload8
 * compiled to eight pieces and inserts). */
#define LANES_REAL(k, p) (((global real_t *)(p))[k])
#define LANES_INDEX(k, p) (((global index_t *)(p))[k])
#define LANES_COUNT(k, p) (((global count_t *)(p))[k])
/* The elements p[idx lane by lane] (idx an index_t) as a T (real_t, index_t,
 * count_t): a gather, and its scatter p[idx lane by lane] = v -- the general
 * case of GATHER_AT and SCATTER_AT below. */
#if LRT_WIDTH == 1
#define GATHER_LANES(T, p, idx) ((p)[idx])
#define SCATTER_LANES(T, p, idx, v) ((p)[idx] = (v))
#else
#define LANE_LIST8(F_, p, idx) F_(p, idx, 0), F_(p, idx, 1), F_(p, idx, 2), F_(p, idx, 3), \
                               F_(p, idx, 4), F_(p, idx, 5), F_(p, idx, 6), F_(p, idx, 7)
#if LRT_WIDTH == 8
#define LANE_LIST(F_, p, idx) LANE_LIST8(F_, p, idx)
#else
#define LANE_LIST(F_, p, idx) LANE_LIST8(F_, p, idx), F_(p, idx, 8), F_(p, idx, 9), F_(p, idx, a), F_(p, idx, b), \
                              F_(p, idx, c), F_(p, idx, d), F_(p, idx, e), F_(p, idx, f)
#endif
#define LANE_LOAD_(p, idx, l) (p)[(idx).s##l]
#define LANE_STORE_(p, idx, l) ((p)[(idx).s##l] = v_.s##l)
#define GATHER_LANES(T, p, idx) ((T)(LANE_LIST(LANE_LOAD_, p, idx)))
#define SCATTER_LANES(T, p, idx, v) do { T v_ = (v); index_t i_ = (idx); LANE_LIST(LANE_STORE_, p, i_); } while (0)
#endif

/* The chains of a compact block (kernels/chain/compact.h), for the split step's
 * gathers and scatters: c lane by lane, and run where they are LRT_WIDTH
 * consecutive chains from c's first lane on -- most blocks where few proposals
 * are invalid -- which the accesses then make as one unaligned vector access
 * instead of LRT_WIDTH scalar ones (the lane-by-lane form is 16 loads and
 * inserts per field, most of the accept kernel's time).  A compacted block is
 * increasing, and strictly so unless its end repeats the last chain (c's last
 * two lanes equal), so it is consecutive where it is strict and spans
 * LRT_WIDTH - 1.  LRT_LANE_RUNS=0 (build option) always goes lane by lane. */
#ifndef LRT_LANE_RUNS
#define LRT_LANE_RUNS 1
#endif
typedef struct {
    index_t c;
    int run;
} lanes_t;
#if LRT_WIDTH == 1
#define GATHER_AT(T, p, L) GATHER_LANES(T, p, (L).c)
#define SCATTER_AT(T, p, L, v) SCATTER_LANES(T, p, (L).c, v)
#else
#if LRT_WIDTH == 8
#define LANES_SPAN(c) ((c).s7 - (c).s0)
#define LANES_STRICT_END(c) ((c).s6 != (c).s7)
#else
#define LANES_SPAN(c) ((c).sf - (c).s0)
#define LANES_STRICT_END(c) ((c).se != (c).sf)
#endif
typedef real_t __attribute__((aligned(sizeof(scalar_t)))) unaligned_real_t;
typedef index_t __attribute__((aligned(4))) unaligned_index_t;
typedef count_t __attribute__((aligned(4))) unaligned_count_t;
#define RUN_LANES(T, p, L) (*(global LRT_CAT(unaligned_, T) *)((p) + (L).c.s0))
#define GATHER_AT(T, p, L) ((L).run ? RUN_LANES(T, p, L) : GATHER_LANES(T, p, (L).c))
#define SCATTER_AT(T, p, L, v) do { T w_ = (v); \
        if ((L).run) RUN_LANES(T, p, L) = w_; else SCATTER_LANES(T, p, (L).c, w_); } while (0)
#endif

/* The real type of the buffers, store_t (and store_lanes_t, one per chain), is
 * real_t's but in one program: LRT_STORE_FLOAT (build option) builds a float64
 * program on the buffers of a float32 one -- the divergence term's stencil
 * paths of a float32 step (chain/stencil_kernels.h, lrt_cl/programs/schedules.py Divergence64) -- whose loads
 * convert to double (STORE_TO_REAL) and whose stores round to float
 * (REAL_TO_STORE).  LANES_STORED(k, p) is element k of such a buffer. */
#if LRT_STORE_FLOAT
#if !LRT_DOUBLE
#error "LRT_STORE_FLOAT is a float64 program on float32 buffers"
#endif
typedef float store_t;
typedef VN(float) store_lanes_t;
#define STORE_TO_REAL(x) CONVERT_REAL(x)
#define REAL_TO_STORE(x) VN(convert_float)(x)
#else
typedef scalar_t store_t;
typedef real_t store_lanes_t;
#define STORE_TO_REAL(x) (x)
#define REAL_TO_STORE(x) (x)
#endif
#define LANES_STORED(k, p) (((global store_lanes_t *)(p))[k])
#if LRT_WIDTH > 1
typedef store_lanes_t __attribute__((aligned(sizeof(store_t)))) unaligned_store_lanes_t;
#endif

#define RL(x) ((real_t)(x))
#define SL(x) ((scalar_t)(x))

#define PI_R RL(3.14159265358979323846)

/* Every helper is forced inline (vectoriser rule V3, docs/performance.md). */
#define LRT_FN static inline __attribute__((always_inline))

/* The chains of compact block k of order, as lanes_t. */
LRT_FN lanes_t lanes_of(uint k, global const int *order)
{
    lanes_t L;
    L.c = LANES_INDEX(k, order);
#if LRT_WIDTH == 1
    L.run = 0;
#else
    L.run = LRT_LANE_RUNS && LANES_STRICT_END(L.c) && LANES_SPAN(L.c) == LRT_WIDTH - 1;
#endif
    return L;
}

/* NaN / infinity tests in plain comparisons, not isnan/isfinite calls (rule V3). */
#define IS_NAN(x) ((x) != (x))
#define IS_FINITE(x) (fabs(x) < RL(INFINITY))

/* 3-vectors as structs of scalars, not OpenCL's double3/float3 (rule V3). */
typedef struct { real_t x, y, z; } vec3;

LRT_FN vec3 v3(real_t x, real_t y, real_t z) { vec3 r = {x, y, z}; return r; }
LRT_FN vec3 v3_add(vec3 a, vec3 b) { return v3(a.x + b.x, a.y + b.y, a.z + b.z); }
LRT_FN vec3 v3_sub(vec3 a, vec3 b) { return v3(a.x - b.x, a.y - b.y, a.z - b.z); }
LRT_FN vec3 v3_scale(vec3 a, real_t s) { return v3(a.x * s, a.y * s, a.z * s); }
LRT_FN vec3 v3_neg(vec3 a) { return v3(-a.x, -a.y, -a.z); }
/* m ? a : b, component by component (a select, not a struct-assigning branch: rule V3) */
LRT_FN vec3 v3_select(mask_t m, vec3 a, vec3 b) { return v3(m ? a.x : b.x, m ? a.y : b.y, m ? a.z : b.z); }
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
