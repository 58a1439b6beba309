/* The CPU's peak for AVX2 arithmetic, per core: independent vaddps alone, vaddps and vmulps
 * mixed, vfmadd alone, independent vdivps, the add latency (one dependent chain), and the
 * store rate for 256-bit and 128-bit vectors (register spills are stores). docs/performance.md
 * ("Ceilings") puts the lanes' measured throughput against these figures.
 *
 *     gcc -O2 -mavx2 -mfma benches/peers/cpu_peak.c -o /tmp/cpu_peak && /tmp/cpu_peak
 *
 * The values stay normal (no subnormal slow path): adds of 1e-7, multiplies by 1. */
#include <immintrin.h>
#include <stdio.h>
#include <time.h>

static double now(void) {
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return t.tv_sec + t.tv_nsec * 1e-9;
}

/* Eight stores of registers x0..x7 (x = ymm or xmm) as inline assembly: in C the compiler
 * would drop repeated stores, or (with a barrier) reload the stored registers each time. */
static float slots[64] __attribute__((aligned(64)));
#define STORE8(x)                                                                        \
    "vmovaps %%" #x "0, 0(%0)\n\tvmovaps %%" #x "1, 32(%0)\n\tvmovaps %%" #x "2, 64(%0)\n\t" \
    "vmovaps %%" #x "3, 96(%0)\n\tvmovaps %%" #x "4, 128(%0)\n\tvmovaps %%" #x "5, 160(%0)\n\t" \
    "vmovaps %%" #x "6, 192(%0)\n\tvmovaps %%" #x "7, 224(%0)"
/* Stores per second over n rounds of eight. */
#define STORE_RATE(x, n)                                                             \
    ({                                                                               \
        double t0_ = now();                                                          \
        for (long k_ = 0; k_ < (n); k_++) __asm__ volatile(STORE8(x) : : "r"(slots) : "memory"); \
        (n) * 8 / (now() - t0_);                                                     \
    })

static void print_store_rate(const char *what, double per_s) {
    printf("%s: %.2f G/s\n", what, per_s / 1e9);
}

int main(void) {
    const long n = 100000000;
    const __m256 one = _mm256_set1_ps(1.0f), c = _mm256_set1_ps(1e-7f);
    __m256 a[8], b[8];
    float sink = 0;
    double t0, t1;

    for (int i = 0; i < 8; i++) a[i] = b[i] = _mm256_set1_ps(1.0f + i * 1e-3f);
    t0 = now();
    for (long k = 0; k < n; k++) {
#pragma GCC unroll 8
        for (int i = 0; i < 8; i++) a[i] = _mm256_add_ps(a[i], c);
    }
    t1 = now();
    for (int i = 0; i < 8; i++) sink += a[i][0];
    printf("vaddps alone:          %.2f G/s\n", n * 8 / (t1 - t0) / 1e9);

    t0 = now();
    for (long k = 0; k < n; k++) {
#pragma GCC unroll 8
        for (int i = 0; i < 8; i++) {
            a[i] = _mm256_add_ps(a[i], c);
            b[i] = _mm256_mul_ps(b[i], one);
        }
    }
    t1 = now();
    for (int i = 0; i < 8; i++) sink += a[i][0] + b[i][0];
    printf("vaddps + vmulps mixed: %.2f G/s\n", n * 16 / (t1 - t0) / 1e9);

    t0 = now();
    for (long k = 0; k < n; k++) {
#pragma GCC unroll 8
        for (int i = 0; i < 8; i++) a[i] = _mm256_fmadd_ps(a[i], one, c);
    }
    t1 = now();
    for (int i = 0; i < 8; i++) sink += a[i][0];
    printf("vfmadd alone:          %.2f G/s\n", n * 8 / (t1 - t0) / 1e9);

    const __m256 d = _mm256_set1_ps(1.0000001f);
    for (int i = 0; i < 8; i++) b[i] = _mm256_set1_ps(1.0f + i * 1e-3f);
    const long nd = n / 10;
    t0 = now();
    for (long k = 0; k < nd; k++) {
#pragma GCC unroll 8
        for (int i = 0; i < 8; i++) b[i] = _mm256_div_ps(b[i], d);
    }
    t1 = now();
    for (int i = 0; i < 8; i++) sink += b[i][0];
    printf("vdivps (independent):  %.3f ns each\n", (t1 - t0) / (nd * 8) * 1e9);

    /* Stores alone, to eight L1-resident slots: 256-bit (ymm) and 128-bit (xmm) registers. */
    print_store_rate("vmovaps store, 256-bit", STORE_RATE(ymm, n));
    print_store_rate("vmovaps store, 128-bit", STORE_RATE(xmm, n));

    __m256 x = a[0];
    t0 = now();
    for (long k = 0; k < n; k++) x = _mm256_add_ps(x, c);
    t1 = now();
    printf("vaddps latency:        %.3f ns\n", (t1 - t0) / n * 1e9);
    printf("(checksum %g)\n", sink + x[0]);
    return 0;
}
