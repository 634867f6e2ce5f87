/* The sampling kernel's interface: the fixed-point sample position, the
 * one-ray kernel every traversal shares, the corner gather and trilinear
 * interpolation the reference caster expands too, and the batch kernel that
 * serves a cell's rays, in several variants (src/kernel/) that all give the
 * same bits.
 *
 * Variants. rf__ctx_init picks one per render context (x->kern) with
 * rf__kernel_select; rf__sample_rays calls through it. The environment
 * variable RF_KERNEL forces one, for tests and benchmarks:
 *   RF_KERNEL=scalar  portable C, no vector instructions (four rays in
 *                     lockstep); the only variant off x86;
 *   RF_KERNEL=sse2    four SSE2 lanes (x86 baseline);
 *   RF_KERNEL=avx2    the same lanes compiled for AVX2 (VEX encoding, no
 *                     FMA), if the CPU has it;
 *   RF_KERNEL=avx512  the same lanes compiled for AVX-512 F/VL/BW/DQ (EVEX
 *                     encoding, 32 registers, no FMA), if the CPU has it;
 *   RF_KERNEL=auto    (or unset, or empty) the best the CPU supports.
 * A name that is unknown or names a variant this build or CPU lacks falls
 * back to auto; rf__kernel_select then reports it (*honoured = 0), and the
 * chosen variant's name is x->kern->name. Further variants (wider lanes)
 * are one more rf__kernel descriptor in the table (kernel/select.c).
 *
 * Included by engine.h after the rays and the context are defined.
 */
#ifndef RAYFRONT_KERNEL_H
#define RAYFRONT_KERNEL_H

#include "ray.h"

/* Take samples k in [r->k, r->kend) from a stored cell; stop early when the
 * opacity reaches the threshold. Returns the samples taken; sets *done when
 * the ray terminated. */
uint32_t rf__sample_cell(const rf__ctx *x, const rf_cell_ref *cell, rf__ray *r, int *done);

/* Cells reach the kernel as views (rf_cell_ref, include/rayfront/provider.h):
 * voxel (0,0,0) of the cell box, the voxels' own type, and strides in voxels
 * between rows and planes: a packed slot of D^3 voxels or a box inside one
 * resident padded array. Voxels convert to float as they are loaded (exact for
 * every rf_dtype), so the arithmetic after the load, and every bit, is the
 * same whatever the type or the layout. The kernels switch on the type once
 * per call and compile a copy of their loop per type (rf__ld inlined with a
 * constant type). */
static inline __attribute__((always_inline)) float rf__ld(const void *p, int dt, ptrdiff_t o) {
  switch (dt) {
  case RF_DTYPE_UINT8: return (float)((const uint8_t *)p)[o];
  case RF_DTYPE_UINT16: return (float)((const uint16_t *)p)[o];
  case RF_DTYPE_INT16: return (float)((const int16_t *)p)[o];
  default: return ((const float *)p)[o];
  }
}

/* Return FN(args..., SHADE, type) with the cell's type as a constant: one
 * copy of an always_inline loop per type. */
#define RF__BY_TYPE(FN, CELL, SHADE, ...)                                              \
  switch ((CELL)->dtype) {                                                            \
  case RF_DTYPE_UINT8: return FN(__VA_ARGS__, SHADE, RF_DTYPE_UINT8);                  \
  case RF_DTYPE_UINT16: return FN(__VA_ARGS__, SHADE, RF_DTYPE_UINT16);                \
  case RF_DTYPE_INT16: return FN(__VA_ARGS__, SHADE, RF_DTYPE_INT16);                  \
  default: return FN(__VA_ARGS__, SHADE, RF_DTYPE_FLOAT32);                            \
  }

/* A packed cell of D^3 voxels of type t at data. */
static inline rf_cell_ref rf__cell_packed(const void *data, rf_dtype t, int D) {
  rf_cell_ref r;
  memset(&r, 0, sizeof r);
  r.data = data;
  r.dtype = t;
  r.row_stride = D;
  r.plane_stride = (int64_t)D * D;
  return r;
}

/* Sample k's fixed-point position on axis a: u0 + (k - k0) du, exactly. */
static inline uint64_t rf__fix_at(const rf__ray *r, int a, int32_t k) {
  return r->u0[a] + (uint64_t)(int64_t)(k - r->k0) * (uint64_t)r->dir->du[a];
}

/* The integer corner (biased by RF__FIX_BIAS) and the fraction of a
 * fixed-point coordinate; the fraction keeps 24 bits, so it converts to
 * float exactly and lies in [0, 1). */
static inline int64_t rf__fix_corner(uint64_t u) { return (int64_t)(u >> RF__FIX_BITS); }
static inline float rf__fix_frac(uint64_t u) {
  return (float)(int32_t)((uint32_t)u >> 8) * 0x1p-24f;
}

/* Advance RF__LANES rays that wait in the same cell together, in lockstep,
 * for as many samples as the shortest has left in the cell, stopping after
 * the sample where any of them terminates (done[l] set). Each ray gets the
 * same bits as from rf__sample_cell; returns the samples taken. Portable C:
 * the scalar variant's step, and the shaded fallback of the others. */
#define RF__LANES 4
uint32_t rf__sample_lanes(const rf__ctx *x, const rf_cell_ref *cell, rf__ray *const *r,
                          int *done);

/* Sample every ray of rays[0, n), all waiting in the same cell, from its k to
 * the end of its span there or to its termination (done[i] set): the work of
 * serving one active cell. Rays are independent, so the order they are
 * processed in changes no bit; each gets the bits of rf__sample_cell.
 * Returns the samples taken. n > 0. */
typedef uint64_t rf__sample_rays_fn(const rf__ctx *x, const rf_cell_ref *cell, rf__ray *const *rays,
                                    int64_t n, int *done);

/* The light sweep's batch: every light ray of rays[0, n), all waiting in
 * the same cell, through rf__light_span's operations (done[i] set when the
 * transmittance falls to RF__LIGHT_ZERO). Returns the samples taken. */
typedef uint64_t rf__light_rays_fn(const rf__ctx *x, const rf_cell_ref *cell, rf__ray *const *rays,
                                   int64_t n, int *done);

/* One variant of the batch kernel. */
typedef struct rf__kernel {
  const char *name;             /* its RF_KERNEL value */
  int (*supported)(void);       /* 1 if the CPU can run it, else 0 */
  rf__sample_rays_fn *sample_rays;
  rf__light_rays_fn *light_rays;
} rf__kernel;

/* The variants built in, from the most portable to the fastest. */
int rf__kernel_count(void);
const rf__kernel *rf__kernel_at(int i);
/* The variant called name if it is built in and supported; else (and for
 * NULL, "" and "auto") the last supported one, with *honoured (may be NULL)
 * 0 if a name other than those was asked for, 1 otherwise. */
const rf__kernel *rf__kernel_pick(const char *name, int *honoured);
/* rf__kernel_pick of the environment's RF_KERNEL. */
const rf__kernel *rf__kernel_select(int *honoured);

/* rf__sample_rays through the context's variant. */
static inline uint64_t rf__sample_rays(const rf__ctx *x, const rf_cell_ref *cell, rf__ray *const *rays,
                                       int64_t n, int *done) {
  return n > 0 ? x->kern->sample_rays(x, cell, rays, n, done) : 0;
}

/* Sample position p = o + (k dt) d in voxel coordinates: integer corner and
 * fraction, computed identically by every path (the cell kernel steps the
 * same fixed-point values, which is exact). */
static inline void rf__sample_coords(const rf__ctx *x, const rf__ray *r, int32_t k, int64_t i[3],
                                     float f[3]) {
  (void)x;
  for (int a = 0; a < 3; a++) {
    uint64_t u = rf__fix_at(r, a, k);
    i[a] = rf__fix_corner(u) - RF__FIX_BIAS;
    f[a] = rf__fix_frac(u);
  }
}

/* Trilinear interpolation of v[8] (index bit 0: x+1, bit 1: y+1, bit 2: z+1). */
static inline float rf__trilerp(const float v[8], const float f[3]) {
  float x00 = v[0] + f[0] * (v[1] - v[0]);
  float x10 = v[2] + f[0] * (v[3] - v[2]);
  float x01 = v[4] + f[0] * (v[5] - v[4]);
  float x11 = v[6] + f[0] * (v[7] - v[6]);
  float y0 = x00 + f[1] * (x10 - x00);
  float y1 = x01 + f[1] * (x11 - x01);
  return y0 + f[2] * (y1 - y0);
}

/* Transfer function, shading and compositing of sample k of ray r. v8 are
 * the corner values, g8 the corner gradients (NULL without shading).
 * Returns 1 if the ray's opacity reached the threshold. */
int rf__shade_composite(const rf__ctx *x, const rf__ray *r, int32_t k, float val,
                        const float *g8x, const float *g8y, const float *g8z, const float f[3],
                        float rgba[4]);

/* The transfer function's opacity at val: the alpha that the kernel's
 * table lookup gives, by the same operations. */
static inline float rf__tf_alpha(const rf__ctx *x, float val) {
  float s = (val - x->tf_lo) * x->tf_inv;
  if (!(s > 0.0f)) s = 0.0f;
  if (s > 1.0f) s = 1.0f;
  float xf = s * (float)(RF_TF_TABLE - 1);
  int i = (int)xf;
  if (i > RF_TF_TABLE - 2) i = RF_TF_TABLE - 2;
  float fr = xf - (float)i;
  const float *a = x->tf_tab + 4 * i + 3, *b = a + 4;
  return a[0] + fr * (b[0] - a[0]);
}

/* ---- the light grid (docs/design.md, "Light and shadows") ---- */
/* A light ray stops once its transmittance would store as 0: it only
 * falls, so the stored value is that of the whole product. */
#define RF__LIGHT_ZERO (0.5f / 65535.0f)
static inline uint16_t rf__light_quant(float T) { return (uint16_t)(T * 65535.0f + 0.5f); }

/* The transmittance towards the light at sample k of ray r: the light grid
 * interpolated trilinearly at the sample's fixed-point position (a pure
 * function of the position, so of (ray, k)). Voxel coordinates below node 0
 * or beyond the last node take the end node. */
static inline float rf__light_at(const rf__ctx *x, const rf__ray *r, int32_t k) {
  int64_t i0[3], i1[3];
  float f[3], v[8];
  for (int a = 0; a < 3; a++) {
    uint64_t u = r->u0[a] + (uint64_t)(int64_t)(k - r->k0) * (uint64_t)r->dir->du[a];
    int64_t c = (int64_t)(u >> RF__FIX_BITS) - RF__FIX_BIAS;
    float fr = (float)(int32_t)((uint32_t)u >> 8) * 0x1p-24f;
    if (x->llevel) { /* the grid of a coarser level: its node coordinate */
      const double p = (((double)c + (double)fr + 0.5) * x->lscale[a] - 0.5) / (double)x->lres;
      const int64_t last = x->ln[a] - 1;
      if (!(p > 0.0) || p >= (double)last) {
        i0[a] = i1[a] = p > 0.0 ? last : 0;
        f[a] = 0.0f;
      } else {
        i0[a] = (int64_t)p;
        i1[a] = i0[a] + 1;
        f[a] = (float)(p - (double)i0[a]);
      }
      continue;
    }
    int64_t q = c < 0 ? 0 : c / x->lres;
    if (c < 0 || q >= x->ln[a] - 1) {
      i0[a] = i1[a] = c < 0 ? 0 : x->ln[a] - 1;
      f[a] = 0.0f;
    } else {
      i0[a] = q;
      i1[a] = q + 1;
      f[a] = ((float)(c - q * x->lres) + fr) * x->lres_inv;
    }
  }
  for (int c = 0; c < 8; c++) {
    int64_t i = (c & 1) ? i1[0] : i0[0], j = (c & 2) ? i1[1] : i0[1], kk = (c & 4) ? i1[2] : i0[2];
    v[c] = (float)x->lgrid[i + x->ln[0] * (j + x->ln[1] * kk)] * (1.0f / 65535.0f);
  }
  return rf__trilerp(v, f);
}

/* Light ray r through a stored cell: T *= 1 - alpha for samples k in
 * [r->k, r->kend), in order, the transmittance kept in r->rgba[0]; stops
 * at RF__LIGHT_ZERO (*done set). Returns the samples taken. (light.c) */
uint32_t rf__light_span(const rf__ctx *x, const rf_cell_ref *cell, rf__ray *r, int *done);
/* rf__light_span of each ray in turn: the portable rf__light_rays_fn. */
uint64_t rf__light_rays_one(const rf__ctx *x, const rf_cell_ref *cell, rf__ray *const *rays,
                            int64_t n, int *done);
/* The light batch through the context's variant. */
static inline uint64_t rf__light_rays(const rf__ctx *x, const rf_cell_ref *cell,
                                      rf__ray *const *rays, int64_t n, int *done) {
  return n > 0 ? x->kern->light_rays(x, cell, rays, n, done) : 0;
}

/* Gather the 8 corner values at integer corner (I,J,K), and with shading the
 * central-difference gradient at each corner, through an accessor AT(i,j,k).
 * Both the cell sampler and the unbricked reference expand this one macro,
 * so they compute every sample with the same operations. */
#define RF__GATHER(AT, I, J, K, V8, GX, GY, GZ, SHADE, HX, HY, HZ)              \
  do {                                                                          \
    for (int rf__c = 0; rf__c < 8; rf__c++) {                                   \
      int rf__i = (I) + (rf__c & 1), rf__j = (J) + ((rf__c >> 1) & 1);          \
      int rf__k = (K) + ((rf__c >> 2) & 1);                                     \
      (V8)[rf__c] = AT(rf__i, rf__j, rf__k);                                    \
      if (SHADE) {                                                              \
        (GX)[rf__c] = (AT(rf__i + 1, rf__j, rf__k) - AT(rf__i - 1, rf__j, rf__k)) * (HX); \
        (GY)[rf__c] = (AT(rf__i, rf__j + 1, rf__k) - AT(rf__i, rf__j - 1, rf__k)) * (HY); \
        (GZ)[rf__c] = (AT(rf__i, rf__j, rf__k + 1) - AT(rf__i, rf__j, rf__k - 1)) * (HZ); \
      }                                                                         \
    }                                                                           \
  } while (0)

/* RF__GATHER's corner values alone (no gradients). */
#define RF__GATHER_VALUES(AT, I, J, K, V8)                                    \
  do {                                                                        \
    for (int rf__c = 0; rf__c < 8; rf__c++)                                   \
      (V8)[rf__c] = AT((I) + (rf__c & 1), (J) + ((rf__c >> 1) & 1),           \
                       (K) + ((rf__c >> 2) & 1));                             \
  } while (0)

#endif
