/* The "avx512" variant of the batch kernel: the four-lane x86 body
 * (kernel/x86_lanes.h) compiled for AVX-512 (F, VL, BW, DQ). The lanes are
 * the same four SSE lanes; what the target buys is the EVEX encoding, with
 * 32 vector registers instead of 16, so the chunked loop keeps its sample
 * values and table positions in registers instead of spilling them. No FMA
 * is generated (-ffp-contract=off), so the bits are those of the other
 * variants. Chosen only when the CPU (and the OS) support all four
 * extensions. */
#include "kernel/common.h"

#ifdef RF__KERNEL_AVX512
#define RF__LANES_TARGET __attribute__((target("avx512f,avx512vl,avx512bw,avx512dq")))
#define RF__LANES_WIDE 1 /* AVX2 registers, eight floats, for the gradient field */
#include "kernel/x86_lanes.h"

static int have_avx512(void) {
  __builtin_cpu_init();
  return __builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512vl") &&
         __builtin_cpu_supports("avx512bw") && __builtin_cpu_supports("avx512dq");
}

const rf__kernel rf__kernel_avx512 = {"avx512", have_avx512, lanes_sample_rays, lanes_light_rays};
#endif
