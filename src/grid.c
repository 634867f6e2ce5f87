/* The cell grid: cutting a volume into cubic cells with ghost voxels, and the
 * balanced pseudo-random home table.
 *
 * Invariant: a stored cell holds, at local (a,b,c), the volume voxel
 * (cx*E - G + a, ...) clamped to the volume, in the volume's type or
 * converted exactly to float, so
 * any sample taken through any cell reads the same values as a sample taken
 * straight from the volume.
 */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "rf_internal.h"

rf_status rf_grid_init(rf_grid *g, const rf_volume_info *info, int cell) {
  rf_status s = rf_volume_info_check(info);
  if (s != RF_OK) return s;
  if (cell < 2 || cell > 1024) return RF_EINVAL;
  memset(g, 0, sizeof *g);
  g->cell = cell;
  g->ghost = RF_GHOST;
  g->cell_dim = cell + 2 * RF_GHOST;
  g->cells_total = 1;
  for (int a = 0; a < 3; a++) {
    g->dims[a] = info->dims[a];
    g->spacing[a] = info->spacing[a];
    int64_t n = (info->dims[a] + cell - 1) / cell;
    if (n > INT32_MAX) return RF_EOVERFLOW;
    g->ncells[a] = (int)n;
    g->cells_total *= n;
    if (g->cells_total > INT32_MAX) return RF_EOVERFLOW;
  }
  g->cell_values = (size_t)g->cell_dim * (size_t)g->cell_dim * (size_t)g->cell_dim;
  return RF_OK;
}

int64_t rf_grid_cell_id(const rf_grid *g, int cx, int cy, int cz) {
  return (int64_t)cx + (int64_t)g->ncells[0] * ((int64_t)cy + (int64_t)g->ncells[1] * cz);
}

void rf_grid_cell_coords(const rf_grid *g, int64_t id, int c[3]) {
  c[0] = (int)(id % g->ncells[0]);
  c[1] = (int)((id / g->ncells[0]) % g->ncells[1]);
  c[2] = (int)(id / ((int64_t)g->ncells[0] * g->ncells[1]));
}

static int64_t clamp64(int64_t v, int64_t lo, int64_t hi) {
  return v < lo ? lo : v > hi ? hi : v;
}

void rf_cell_z_range(const rf_grid *g, int64_t cell, int64_t *zlo, int64_t *zhi) {
  int c[3];
  rf_grid_cell_coords(g, cell, c);
  int64_t base = (int64_t)c[2] * g->cell - g->ghost;
  *zlo = clamp64(base, 0, g->dims[2] - 1);
  *zhi = clamp64(base + g->cell_dim - 1, 0, g->dims[2] - 1) + 1;
}

static float voxel_float(rf_dtype t, const void *p, size_t idx) {
  switch (t) {
  case RF_DTYPE_UINT8: return (float)((const uint8_t *)p)[idx];
  case RF_DTYPE_UINT16: return (float)((const uint16_t *)p)[idx];
  case RF_DTYPE_INT16: return (float)((const int16_t *)p)[idx];
  case RF_DTYPE_FLOAT32: return ((const float *)p)[idx];
  }
  return 0.0f;
}

/* What both extractions check and need: the cell box's first voxel b[3]
 * (unclamped), or the status for bad arguments or a slab that misses it. */
static rf_status cell_box(const rf_grid *g, rf_dtype dtype, const void *slab, const void *dst,
                          int64_t z0, int64_t nz, int64_t cell, int64_t b[3]) {
  if (!g || !slab || !dst || cell < 0 || cell >= g->cells_total) return RF_EINVAL;
  if (rf_dtype_size(dtype) == 0) return RF_EDTYPE;
  int64_t zlo, zhi;
  rf_cell_z_range(g, cell, &zlo, &zhi);
  if (zlo < z0 || zhi > z0 + nz) return RF_ERANGE;
  int c[3];
  rf_grid_cell_coords(g, cell, c);
  for (int a = 0; a < 3; a++) b[a] = (int64_t)c[a] * g->cell - g->ghost;
  return RF_OK;
}

rf_status rf_cell_extract(const rf_grid *g, rf_dtype dtype, const void *slab, int64_t z0,
                          int64_t nz, int64_t cell, float *dst) {
  int64_t b[3];
  rf_status s = cell_box(g, dtype, slab, dst, z0, nz, cell, b);
  if (s != RF_OK) return s;
  const int D = g->cell_dim;
  size_t nx = (size_t)g->dims[0], nxy = nx * (size_t)g->dims[1];
  size_t o = 0;
  for (int k = 0; k < D; k++) {
    size_t zk = (size_t)(clamp64(b[2] + k, 0, g->dims[2] - 1) - z0);
    for (int j = 0; j < D; j++) {
      size_t row = zk * nxy + (size_t)clamp64(b[1] + j, 0, g->dims[1] - 1) * nx;
      for (int i = 0; i < D; i++)
        dst[o++] = voxel_float(dtype, slab, row + (size_t)clamp64(b[0] + i, 0, g->dims[0] - 1));
    }
  }
  return RF_OK;
}

rf_status rf_cell_extract_native(const rf_grid *g, rf_dtype dtype, const void *slab, int64_t z0,
                                 int64_t nz, int64_t cell, void *dst) {
  int64_t b[3];
  rf_status s = cell_box(g, dtype, slab, dst, z0, nz, cell, b);
  if (s != RF_OK) return s;
  const size_t vs = rf_dtype_size(dtype);
  const int D = g->cell_dim;
  size_t nx = (size_t)g->dims[0], nxy = nx * (size_t)g->dims[1];
  const char *src = slab;
  char *out = dst;
  /* Each row: the run inside the volume in one copy, the ghosts beyond its
   * ends the edge voxel repeated (the clamp, as rf_cell_extract). */
  const int64_t in0 = b[0] < 0 ? -b[0] : 0;
  const int64_t in1 = g->dims[0] - b[0] < D ? g->dims[0] - b[0] : D;
  const size_t left = (size_t)in0 * vs, run = (size_t)(in1 - in0) * vs;
  for (int k = 0; k < D; k++) {
    size_t zk = (size_t)(clamp64(b[2] + k, 0, g->dims[2] - 1) - z0);
    for (int j = 0; j < D; j++, out += (size_t)D * vs) {
      const char *row = src + (zk * nxy + (size_t)clamp64(b[1] + j, 0, g->dims[1] - 1) * nx) * vs;
      for (size_t i = 0; i < left; i += vs) memcpy(out + i, row, vs);
      memcpy(out + left, row + (size_t)(b[0] + in0) * vs, run);
      for (size_t i = left + run; i < (size_t)D * vs; i += vs)
        memcpy(out + i, row + (nx - 1) * vs, vs);
    }
  }
  return RF_OK;
}

/* ---- cells as views (rf_internal.h) ---- */

/* The range of nk x nj rows of n values of type T (plane and row strides
 * in values), one function per type: the integer ones keep their running
 * minimum and maximum in that type, a loop the compiler vectorises, and
 * convert the two once (exact and order-preserving, so the same floats as
 * converting every value first); float32 ignores NaNs. No value, or only
 * NaNs: lo > hi (rf__values_range). */
#define RF__RANGE_FN(NAME, T, A, B)                                                      \
  static void NAME(const void *base, int nk, int nj, ptrdiff_t ps, ptrdiff_t rs, size_t n, \
                   float *lo, float *hi) {                                              \
    T a = (A), b = (B);                                                                 \
    for (int k = 0; k < nk; k++)                                                        \
      for (int j = 0; j < nj; j++) {                                                    \
        const T *p = (const T *)base + ps * k + rs * j;                                 \
        for (size_t i = 0; i < n; i++) {                                                \
          a = p[i] < a ? p[i] : a;                                                      \
          b = p[i] > b ? p[i] : b;                                                      \
        }                                                                               \
      }                                                                                 \
    *lo = (float)a;                                                                     \
    *hi = (float)b;                                                                     \
  }
RF__RANGE_FN(range_u8, uint8_t, UINT8_MAX, 0)
RF__RANGE_FN(range_u16, uint16_t, UINT16_MAX, 0)
RF__RANGE_FN(range_i16, int16_t, INT16_MAX, INT16_MIN)
RF__RANGE_FN(range_f32, float, INFINITY, -INFINITY)
#undef RF__RANGE_FN

static int range_of(rf_dtype t, const void *base, int nk, int nj, ptrdiff_t ps, ptrdiff_t rs,
                    size_t n, float *lo, float *hi) {
  switch (t) {
  case RF_DTYPE_UINT8: range_u8(base, nk, nj, ps, rs, n, lo, hi); break;
  case RF_DTYPE_UINT16: range_u16(base, nk, nj, ps, rs, n, lo, hi); break;
  case RF_DTYPE_INT16: range_i16(base, nk, nj, ps, rs, n, lo, hi); break;
  case RF_DTYPE_FLOAT32: range_f32(base, nk, nj, ps, rs, n, lo, hi); break;
  default: *lo = INFINITY, *hi = -INFINITY; break; /* not a type: no value */
  }
  return *lo <= *hi;
}

void rf__cell_minmax(const rf_cell_ref *c, int D, float *lo, float *hi) {
  if (!range_of(c->dtype, c->data, D, D, (ptrdiff_t)c->plane_stride, (ptrdiff_t)c->row_stride,
                (size_t)D, lo, hi))
    *lo = *hi = 0.0f; /* all NaN */
}

int rf__values_range(rf_dtype t, const void *v, size_t n, float *lo, float *hi) {
  return range_of(t, v, 1, 1, 0, 0, n, lo, hi);
}

void rf__cell_to_float(const rf_cell_ref *c, int D, float *dst) {
  const char *base = c->data;
  const size_t vs = rf_dtype_size(c->dtype);
  for (int k = 0; k < D; k++)
    for (int j = 0; j < D; j++) {
      const char *row = base + (size_t)(k * c->plane_stride + j * c->row_stride) * vs;
      for (int i = 0; i < D; i++) *dst++ = voxel_float(c->dtype, row, (size_t)i);
    }
}

void rf__cell_pack(const rf_cell_ref *c, int D, void *dst) {
  const char *base = c->data;
  const size_t vs = rf_dtype_size(c->dtype), row = (size_t)D * vs;
  char *out = dst;
  for (int k = 0; k < D; k++)
    for (int j = 0; j < D; j++, out += row)
      memcpy(out, base + (size_t)(k * c->plane_stride + j * c->row_stride) * vs, row);
}

rf_status rf__padded_init(rf__padded *p, const rf_grid *g, rf_dtype t) {
  memset(p, 0, sizeof *p);
  p->vs = rf_dtype_size(t);
  if (p->vs == 0) return RF_EDTYPE;
  p->dtype = t;
  p->G = g->ghost;
  size_t n = p->vs;
  for (int a = 0; a < 3; a++) {
    p->n[a] = (int64_t)g->ncells[a] * g->cell + 2 * g->ghost;
    if (rf__mul_size(n, (size_t)p->n[a], &n)) return RF_EOVERFLOW;
  }
  p->rs = p->n[0];
  p->ps = p->n[0] * p->n[1];
  p->bytes = n;
  p->data = rf__malloc(n);
  return p->data ? RF_OK : RF_ENOMEM;
}

void rf__padded_free(rf__padded *p) {
  free(p->data);
  p->data = NULL;
}

static char *padded_at(const rf__padded *p, int64_t i, int64_t j, int64_t k) {
  return (char *)p->data + (size_t)(i + p->rs * j + p->ps * k) * p->vs;
}

void rf__padded_put(rf__padded *p, const rf_grid *g, const void *planes, int64_t z0, int64_t nz) {
  const int64_t nx = g->dims[0], ny = g->dims[1], G = p->G;
  const size_t vs = p->vs, row = (size_t)nx * vs;
  for (int64_t z = z0; z < z0 + nz; z++) {
    const char *src = (const char *)planes + (size_t)(z - z0) * (size_t)ny * row;
    for (int64_t y = 0; y < ny; y++) {
      char *d = padded_at(p, 0, y + G, z + G);
      memcpy(d + (size_t)G * vs, src + (size_t)y * row, row);
      for (int64_t i = 0; i < G; i++) memcpy(d + (size_t)i * vs, d + (size_t)G * vs, vs);
      for (int64_t i = G + nx; i < p->n[0]; i++)
        memcpy(d + (size_t)i * vs, d + (size_t)(G + nx - 1) * vs, vs);
    }
    const size_t prow = (size_t)p->rs * vs;
    for (int64_t y = 0; y < G; y++) memcpy(padded_at(p, 0, y, z + G), padded_at(p, 0, G, z + G), prow);
    for (int64_t y = G + ny; y < p->n[1]; y++)
      memcpy(padded_at(p, 0, y, z + G), padded_at(p, 0, G + ny - 1, z + G), prow);
  }
}

void rf__padded_get(const rf__padded *p, const rf_grid *g, int64_t z, void *plane) {
  const size_t row = (size_t)g->dims[0] * p->vs;
  for (int64_t y = 0; y < g->dims[1]; y++)
    memcpy((char *)plane + (size_t)y * row,
           padded_at((rf__padded *)p, p->G, y + p->G, z + p->G), row);
}

void rf__padded_finish(rf__padded *p, const rf_grid *g) {
  const int64_t nz = g->dims[2], G = p->G;
  const size_t plane = (size_t)p->ps * p->vs;
  for (int64_t z = 0; z < G; z++) memcpy(padded_at(p, 0, 0, z), padded_at(p, 0, 0, G), plane);
  for (int64_t z = G + nz; z < p->n[2]; z++)
    memcpy(padded_at(p, 0, 0, z), padded_at(p, 0, 0, G + nz - 1), plane);
}

rf_cell_ref rf__padded_cell(const rf__padded *p, const rf_grid *g, int64_t cell) {
  int c[3];
  rf_grid_cell_coords(g, cell, c);
  rf_cell_ref r;
  memset(&r, 0, sizeof r);
  /* the cell box starts at volume voxel c E - G, padded index c E */
  r.data = padded_at(p, (int64_t)c[0] * g->cell, (int64_t)c[1] * g->cell, (int64_t)c[2] * g->cell);
  r.dtype = p->dtype;
  r.row_stride = p->rs;
  r.plane_stride = p->ps;
  return r;
}

void rf_values_minmax_native(rf_dtype t, const void *v, size_t n, float *lo, float *hi) {
  if (!rf__values_range(t, v, n, lo, hi)) *lo = *hi = 0.0f; /* empty or all NaN */
}

void rf_values_minmax(const float *v, size_t n, float *lo, float *hi) {
  float a = INFINITY, b = -INFINITY;
  for (size_t i = 0; i < n; i++) {
    if (v[i] < a) a = v[i];
    if (v[i] > b) b = v[i];
  }
  if (a > b) a = b = 0.0f; /* empty or all NaN */
  *lo = a;
  *hi = b;
}

rf_status rf_home_assign(int64_t cells, int workers, uint64_t seed, int32_t *home) {
  if (cells < 0 || workers < 1 || !home) return RF_EINVAL;
  int32_t *perm = rf__malloc((size_t)(cells > 0 ? cells : 1) * sizeof *perm);
  if (!perm) return RF_ENOMEM;
  for (int64_t i = 0; i < cells; i++) perm[i] = (int32_t)i;
  uint64_t st = seed ^ 0x5241594652304e54ull; /* "RAYFR0NT" */
  for (int64_t i = cells - 1; i > 0; i--) {  /* Fisher-Yates */
    int64_t j = (int64_t)(rf__splitmix64(&st) % (uint64_t)(i + 1));
    int32_t t = perm[i];
    perm[i] = perm[j];
    perm[j] = t;
  }
  for (int64_t i = 0; i < cells; i++) home[perm[i]] = (int32_t)(i % workers);
  free(perm);
  return RF_OK;
}
