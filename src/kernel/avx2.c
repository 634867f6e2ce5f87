/* The "avx2" variant of the batch kernel: the four-lane x86 body
 * (kernel/x86_lanes.h) compiled for AVX2, whose VEX three-operand forms of
 * the same SSE instructions save register copies. The target adds no FMA,
 * so the arithmetic and the bits stay those of the other variants. Chosen
 * only when the CPU (and the OS) support AVX2. */
#include "kernel/common.h"

#ifdef RF__KERNEL_AVX2
#define RF__LANES_TARGET __attribute__((target("avx2")))
#define RF__LANES_WIDE 1 /* AVX2 registers, eight floats, for the gradient field */
#include "kernel/x86_lanes.h"

static int have_avx2(void) {
  __builtin_cpu_init();
  return __builtin_cpu_supports("avx2") != 0;
}

const rf__kernel rf__kernel_avx2 = {"avx2", have_avx2, lanes_sample_rays, lanes_light_rays};
#endif
