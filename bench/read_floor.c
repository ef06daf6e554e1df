/*
 * The floor that memory puts under one reward of a 12-100-100-1 model.
 *
 * A single reward must read every weight once: 11,501 f32 = 46,004 bytes.
 * When that is more than the L1 data cache (32 KiB on Zen 3), each call
 * streams part or all of it from L2, and no kernel can be faster than the
 * read alone. This program times the read alone (AVX2 loads summed into
 * eight accumulators, no multiplies), back to back as a benchmark of
 * `r4_reward` calls it:
 *
 *   forward     every call reads the weights in the same order (what the
 *               exact kernel does today);
 *   serpentine  every other call reads them in reverse, so each call starts
 *               on what the last one read last (the best order a kernel could
 *               use without changing any output's summation order);
 *   in L1       a quarter of the bytes, for the L1 rate.
 *
 * It also measures the clock with a chain of dependent integer adds, to
 * state the rates in bytes per cycle.
 *
 *   gcc -O2 -mavx2 -o read_floor bench/read_floor.c && ./read_floor
 */
#include <immintrin.h>
#include <stdio.h>
#include <stdlib.h>
#include <time.h>

static double now(void) {
  struct timespec t;
  clock_gettime(CLOCK_MONOTONIC, &t);
  return t.tv_sec + t.tv_nsec * 1e-9;
}

#define ACC8(base)                                              \
  do {                                                          \
    const float *q = (base);                                    \
    a0 = _mm256_add_ps(a0, _mm256_load_ps(q));                  \
    a1 = _mm256_add_ps(a1, _mm256_load_ps(q + 8));              \
    a2 = _mm256_add_ps(a2, _mm256_load_ps(q + 16));             \
    a3 = _mm256_add_ps(a3, _mm256_load_ps(q + 24));             \
    a4 = _mm256_add_ps(a4, _mm256_load_ps(q + 32));             \
    a5 = _mm256_add_ps(a5, _mm256_load_ps(q + 40));             \
    a6 = _mm256_add_ps(a6, _mm256_load_ps(q + 48));             \
    a7 = _mm256_add_ps(a7, _mm256_load_ps(q + 56));             \
  } while (0)

/* Eight independent sums cover the add latency, so the loop is bound by the
 * loads. n is a multiple of 64. */
__attribute__((noinline)) static __m256 sweep(const float *p, size_t n, int reverse) {
  __m256 a0 = _mm256_setzero_ps(), a1 = a0, a2 = a0, a3 = a0, a4 = a0, a5 = a0, a6 = a0, a7 = a0;
  if (!reverse) {
    for (size_t i = 0; i < n; i += 64) ACC8(p + i);
  } else {
    for (size_t i = n; i > 0; i -= 64) ACC8(p + i - 64);
  }
  return _mm256_add_ps(_mm256_add_ps(_mm256_add_ps(a0, a1), _mm256_add_ps(a2, a3)),
                       _mm256_add_ps(_mm256_add_ps(a4, a5), _mm256_add_ps(a6, a7)));
}

static double clock_ghz(void) {
  long n = 300000000;
  unsigned long x = 0;
  double t = now();
  for (long i = 0; i < n; i++) {
    __asm__ volatile("add $1,%0\n\tadd $1,%0\n\tadd $1,%0\n\tadd $1,%0\n\tadd $1,%0\n\t"
                     "add $1,%0\n\tadd $1,%0\n\tadd $1,%0\n\tadd $1,%0\n\tadd $1,%0"
                     : "+r"(x));
  }
  return n * 10.0 / (now() - t) / 1e9;
}

/* Best of 5 batches of 200,000 sweeps, in µs per sweep. */
static double time_sweeps(const float *p, size_t n, int serpentine, float *sink) {
  double best = 1e9;
  for (int b = 0; b < 5; b++) {
    __m256 acc = _mm256_setzero_ps();
    int reps = 200000;
    double t = now();
    for (int r = 0; r < reps; r++) acc = _mm256_add_ps(acc, sweep(p, n, serpentine ? (r & 1) : 0));
    double dt = (now() - t) / reps * 1e6;
    float o[8];
    _mm256_storeu_ps(o, acc);
    *sink += o[0];
    if (dt < best) best = dt;
  }
  return best;
}

int main(void) {
  const size_t model = 12 * 100 + 100 + 100 * 100 + 100 + 100 + 1; /* f32 values */
  const size_t n = (model + 63) / 64 * 64;
  float *p = aligned_alloc(64, n * sizeof(float));
  if (!p) return 1;
  for (size_t i = 0; i < n; i++) p[i] = 1e-9f * (float)i;
  double ghz = clock_ghz();
  float sink = 0;
  printf("clock: %.2f GHz (dependent integer adds)\n", ghz);
  printf("weights of 12-100-100-1: %zu B\n", model * sizeof(float));
  struct { const char *name; size_t n; int serp; } cases[] = {
      {"forward   ", n, 0}, {"serpentine", n, 1}, {"in L1     ", n / 4 / 64 * 64, 0}};
  for (int c = 0; c < 3; c++) {
    double us = time_sweeps(p, cases[c].n, cases[c].serp, &sink);
    double bytes = cases[c].n * sizeof(float);
    printf("%s %6.0f B: %.3f us per read, %.1f B/cycle\n", cases[c].name, bytes, us,
           bytes / (us * 1e-6 * ghz * 1e9));
  }
  if (sink == 12345.0f) printf("%g\n", sink);
  free(p);
  return 0;
}
