/* fma_peak.c - this CPU's multiply-add peak, independent of any OpenCL compiler (the
 * roofline's denominator, experiments/roofline.py): per thread 12 independent chains of
 * 256-bit fused multiply-adds (latency 4 x 2 ports on Zen 3, with margin), in registers.
 *
 *   gcc -O2 -mavx2 -mfma -pthread -o fma_peak fma_peak.c && ./fma_peak THREADS
 *
 * prints "f64 GFLOP/s f32 GFLOP/s" (a multiply-add counts 2). */
#include <immintrin.h>
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <time.h>

static const long ITER = 100000000L;

static double now(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return t.tv_sec + 1e-9 * t.tv_nsec;
}

#define CHAINS(T, SET, FMA, ADD)                                                              \
    T a = SET(0.999999), b = SET(1e-7);                                                       \
    T x0 = SET(0), x1 = SET(1), x2 = SET(2), x3 = SET(3), x4 = SET(4), x5 = SET(5), x6 = SET(6), \
      x7 = SET(7), x8 = SET(8), x9 = SET(9), x10 = SET(10), x11 = SET(11);                    \
    for (long k = 0; k < ITER; ++k) {                                                         \
        x0 = FMA(x0, a, b); x1 = FMA(x1, a, b); x2 = FMA(x2, a, b); x3 = FMA(x3, a, b);      \
        x4 = FMA(x4, a, b); x5 = FMA(x5, a, b); x6 = FMA(x6, a, b); x7 = FMA(x7, a, b);      \
        x8 = FMA(x8, a, b); x9 = FMA(x9, a, b); x10 = FMA(x10, a, b); x11 = FMA(x11, a, b);  \
    }                                                                                         \
    T s = ADD(ADD(ADD(x0, x1), ADD(x2, x3)), ADD(ADD(x4, x5), ADD(x6, x7)));                 \
    s = ADD(s, ADD(ADD(x8, x9), ADD(x10, x11)));

static void *run_pd(void *out)
{
    CHAINS(__m256d, _mm256_set1_pd, _mm256_fmadd_pd, _mm256_add_pd)
    *(double *)out = s[0];
    return 0;
}

static void *run_ps(void *out)
{
    CHAINS(__m256, _mm256_set1_ps, _mm256_fmadd_ps, _mm256_add_ps)
    *(double *)out = s[0];
    return 0;
}

static double gflops(void *(*fn)(void *), int threads, int lanes)
{
    pthread_t th[64];
    double out[64];
    double t = now();
    for (int i = 0; i < threads; ++i) pthread_create(&th[i], 0, fn, &out[i]);
    for (int i = 0; i < threads; ++i) pthread_join(th[i], 0);
    return (double)threads * ITER * 12 * lanes * 2 / (now() - t) / 1e9;
}

int main(int argc, char **argv)
{
    int threads = argc > 1 ? atoi(argv[1]) : 1;
    if (threads < 1 || threads > 64) return 2;
    printf("%.1f %.1f\n", gflops(run_pd, threads, 4), gflops(run_ps, threads, 8));
    return 0;
}
