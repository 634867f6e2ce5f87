/* The one-ray sampling kernel and the portable batch kernel: trilinear
 * interpolation inside a stored cell, the transfer-function lookup, optional
 * headlight Blinn-Phong shading on the central-difference gradient, and
 * front-to-back emission-absorption compositing with early ray termination.
 * The baselines sample through rf__sample_cell; the reference caster shares
 * rf__shade_composite (and RF__GATHER), so the images agree to the bit. The
 * "scalar" variant serves a cell's batch four rays in lockstep, in plain C:
 * the same operations lane by lane, so the same bits. */
#include "kernel/common.h"

static inline void tf_eval(const rf__ctx *x, float val, float out[4]) {
  float s = (val - x->tf_lo) * x->tf_inv;
  if (!(s > 0.0f)) s = 0.0f; /* also maps NaN to 0 */
  if (s > 1.0f) s = 1.0f;
  float xf = s * (float)(RF_TF_TABLE - 1);
  int i = (int)xf;
  if (i > RF_TF_TABLE - 2) i = RF_TF_TABLE - 2;
  float fr = xf - (float)i;
  const float *a = x->tf_tab + 4 * i, *b = a + 4;
  for (int c = 0; c < 4; c++) out[c] = a[c] + fr * (b[c] - a[c]);
}

/* b^e: an integral exponent in [0, 64] by repeated squaring (a fixed
 * sequence of float products, much cheaper than powf), else powf. */
static inline float pow_shine(float b, float e) {
  int n = (int)e;
  if ((float)n != e || n < 0 || n > 64) return powf(b, e);
  float r = 1.0f, p = b;
  for (; n; n >>= 1) {
    if (n & 1) r *= p;
    p *= p;
  }
  return r;
}

static void shade(const rf__ctx *x, const rf__ray *r, const float *gx, const float *gy,
                  const float *gz, const float f[3], float col[4]) {
  float n[3] = {rf__trilerp(gx, f), rf__trilerp(gy, f), rf__trilerp(gz, f)};
  float n2 = n[0] * n[0] + n[1] * n[1] + n[2] * n[2];
  if (!(n2 > 1e-12f)) return; /* flat: leave the colour unshaded */
  float inv = 1.0f / sqrtf(n2);
  /* Headlight: light and half vector both point back along the ray. */
  const double *d = r->dir->d;
  float ndl = -(n[0] * (float)d[0] + n[1] * (float)d[1] + n[2] * (float)d[2]) * inv;
  if (ndl < 0) ndl = -ndl;
  float spec = pow_shine(ndl, x->light_shine) * x->light_ks;
  float k = x->light_ka + x->light_kd * ndl;
  for (int c = 0; c < 3; c++) {
    float v = col[c] * k + spec;
    col[c] = v > 1.0f ? 1.0f : v;
  }
}

/* The directional light (x->lit): two-sided diffuse on n.l and specular on
 * n.h, h the half vector between the light and the eye (-d), both scaled by
 * the transmittance T; the ambient term is not. */
static void shade_lit(const rf__ctx *x, const rf__ray *r, const float *gx, const float *gy,
                      const float *gz, const float f[3], float T, float col[4]) {
  float n[3] = {rf__trilerp(gx, f), rf__trilerp(gy, f), rf__trilerp(gz, f)};
  float n2 = n[0] * n[0] + n[1] * n[1] + n[2] * n[2];
  if (!(n2 > 1e-12f)) return; /* flat: leave the colour unshaded */
  float inv = 1.0f / sqrtf(n2);
  const float *L = x->light_f, *h;
  float hr[3];
  if (x->half) {
    h = x->half + 3 * r->frame;
  } else {
    rf__light_half(x, r->dir->d, hr);
    h = hr;
  }
  float ndl = (n[0] * L[0] + n[1] * L[1] + n[2] * L[2]) * inv;
  float ndh = (n[0] * h[0] + n[1] * h[1] + n[2] * h[2]) * inv;
  if (ndl < 0) ndl = -ndl;
  if (ndh < 0) ndh = -ndh;
  float spec = pow_shine(ndh, x->light_shine) * x->light_ks * T;
  float k = x->light_ka + x->light_kd * ndl * T;
  for (int c = 0; c < 3; c++) {
    float v = col[c] * k + spec;
    col[c] = v > 1.0f ? 1.0f : v;
  }
}

/* The light at sample k of an opaque sample: shaded, shade_lit; unshaded
 * with shadows, emission times ka + (1 - ka) T. */
static inline void light_sample(const rf__ctx *x, const rf__ray *r, int32_t k, const float *gx,
                                const float *gy, const float *gz, const float f[3],
                                float col[4]) {
  float T = x->lgrid ? rf__light_at(x, r, k) : 1.0f;
  if (gx) {
    shade_lit(x, r, gx, gy, gz, f, T, col);
  } else if (x->lgrid) {
    float m = x->light_ka + (1.0f - x->light_ka) * T;
    for (int c = 0; c < 3; c++) col[c] *= m;
  }
}

static inline int composite(const rf__ctx *x, const rf__ray *r, int32_t k, float val,
                            const float *gx, const float *gy, const float *gz, const float f[3],
                            float rgba[4], float thr) {
  float col[4];
  tf_eval(x, val, col);
  if (col[3] <= 0.0f) return 0; /* adds exactly nothing */
  if (x->lit) light_sample(x, r, k, gx, gy, gz, f, col);
  else if (gx) shade(x, r, gx, gy, gz, f, col);
  float w = (1.0f - rgba[3]) * col[3];
  rgba[0] += w * col[0];
  rgba[1] += w * col[1];
  rgba[2] += w * col[2];
  rgba[3] += w;
  return rgba[3] >= thr;
}

int rf__shade_composite(const rf__ctx *x, const rf__ray *r, int32_t k, float val,
                        const float *gx, const float *gy, const float *gz, const float f[3],
                        float rgba[4]) {
  return composite(x, r, k, val, gx, gy, gz, f, rgba, x->s->opacity_threshold);
}

/* The local corner index of fixed-point coordinate u in a cell whose first
 * stored voxel (ghosts included) is at biased index base; only rounding can
 * clamp, and the ghosts leave half a voxel of slack either side. */
static inline int local_index(uint64_t u, int64_t base, int low, int lim) {
  int64_t li = rf__fix_corner(u) - base;
  return (int)(li < low ? low : li > lim ? lim : li);
}

static inline __attribute__((always_inline)) uint32_t
sample_span(const rf__ctx *x, const rf_cell_ref *cell, rf__ray *r, int *done, const int shading,
            const int dt) {
  const int D = x->g.cell_dim, E = x->g.cell, G = x->g.ghost;
  const ptrdiff_t RS = (ptrdiff_t)cell->row_stride, PS = (ptrdiff_t)cell->plane_stride;
  const void *cv = cell->data;
  int64_t base[3];
  uint64_t u[3];
  for (int a = 0; a < 3; a++) {
    base[a] = (int64_t)r->c[a] * E - G + RF__FIX_BIAS;
    u[a] = rf__fix_at(r, a, r->k);
  }
  const int64_t *du = r->dir->du;
  const uint64_t du0 = (uint64_t)du[0], du1 = (uint64_t)du[1], du2 = (uint64_t)du[2];
  const float hx = (float)(0.5 * x->inv_sp[0]), hy = (float)(0.5 * x->inv_sp[1]),
              hz = (float)(0.5 * x->inv_sp[2]);
  const int lim = D - 2 - (shading ? 1 : 0), low = shading ? 1 : 0;
  const float thr = x->s->opacity_threshold;
  /* The colour lives in locals, so stores to it cannot alias the cell. */
  float rgba[4] = {r->rgba[0], r->rgba[1], r->rgba[2], r->rgba[3]};
  const int32_t k0 = r->k, kend = r->kend;
  int32_t k = k0;
  *done = 0;
  /* Voxel (i,j,k) relative to the sample's corner, at offset o. */
#define RF__CELL_AT(i, j, k) rf__ld(cv, dt, o + (i) + RS * (j) + PS * (k))
  while (k < kend) {
    float f[3] = {rf__fix_frac(u[0]), rf__fix_frac(u[1]), rf__fix_frac(u[2])};
    const ptrdiff_t o = local_index(u[0], base[0], low, lim) +
                        RS * local_index(u[1], base[1], low, lim) +
                        PS * local_index(u[2], base[2], low, lim);
    float v8[8], gx[8], gy[8], gz[8];
    RF__GATHER(RF__CELL_AT, 0, 0, 0, v8, gx, gy, gz, shading, hx, hy, hz);
    u[0] += du0;
    u[1] += du1;
    u[2] += du2;
    k++;
    if (composite(x, r, k - 1, rf__trilerp(v8, f), shading ? gx : NULL, gy, gz, f, rgba, thr)) {
      *done = 1;
      break;
    }
  }
#undef RF__CELL_AT
  for (int c = 0; c < 4; c++) r->rgba[c] = rgba[c];
  r->k = k;
  return (uint32_t)(k - k0);
}

/* ---- lanes: RF__LANES rays of one cell in lockstep ----
 * The same per-sample operations as sample_span, lane by lane, so every ray
 * gets the same bits as from the one-ray kernel; interleaving independent
 * rays only hides latency. Compositing is branch-free: a zero-opacity sample
 * adds (1 - a) * 0 * colour = +0 to every channel, which changes nothing
 * (colours are finite and the accumulated colour is never -0). */
static inline __attribute__((always_inline)) uint32_t
lanes_span(const rf__ctx *x, const rf_cell_ref *cell, rf__ray *const *r, int *done,
           const int shading, const int dt) {
  enum { L = RF__LANES };
  const int D = x->g.cell_dim, E = x->g.cell, G = x->g.ghost;
  const ptrdiff_t RS = (ptrdiff_t)cell->row_stride, PS = (ptrdiff_t)cell->plane_stride;
  const void *cv = cell->data;
  const int lim = D - 2 - (shading ? 1 : 0), low = shading ? 1 : 0;
  const float hx = (float)(0.5 * x->inv_sp[0]), hy = (float)(0.5 * x->inv_sp[1]),
              hz = (float)(0.5 * x->inv_sp[2]);
  const float thr = x->s->opacity_threshold;
  int64_t base[3];
  uint64_t u[3][L], du[3][L];
  float rgba[L][4];
  int32_t m = INT32_MAX;
  for (int a = 0; a < 3; a++) base[a] = (int64_t)r[0]->c[a] * E - G + RF__FIX_BIAS;
  for (int l = 0; l < L; l++) {
    for (int a = 0; a < 3; a++) {
      u[a][l] = rf__fix_at(r[l], a, r[l]->k);
      du[a][l] = (uint64_t)r[l]->dir->du[a];
    }
    for (int c = 0; c < 4; c++) rgba[l][c] = r[l]->rgba[c];
    if (r[l]->kend - r[l]->k < m) m = r[l]->kend - r[l]->k;
  }
  int32_t n = 0;
  int term = 0;
#define RF__CELL_AT(i, j, k) rf__ld(cv, dt, o + (i) + RS * (j) + PS * (k))
  while (n < m && !term) {
    float val[L], f[L][3], col[L][4];
    float gx[L][8], gy[L][8], gz[L][8];
    for (int l = 0; l < L; l++) {
      float v8[8];
      const ptrdiff_t o = local_index(u[0][l], base[0], low, lim) +
                          RS * local_index(u[1][l], base[1], low, lim) +
                          PS * local_index(u[2][l], base[2], low, lim);
      for (int a = 0; a < 3; a++) {
        f[l][a] = rf__fix_frac(u[a][l]);
        u[a][l] += du[a][l];
      }
      RF__GATHER(RF__CELL_AT, 0, 0, 0, v8, gx[l], gy[l], gz[l], shading, hx, hy, hz);
      val[l] = rf__trilerp(v8, f[l]);
    }
    for (int l = 0; l < L; l++) tf_eval(x, val[l], col[l]);
    if (x->lit)
      for (int l = 0; l < L; l++) {
        if (col[l][3] > 0.0f)
          light_sample(x, r[l], r[l]->k + n, shading ? gx[l] : NULL, gy[l], gz[l], f[l], col[l]);
      }
    else if (shading)
      for (int l = 0; l < L; l++)
        if (col[l][3] > 0.0f) shade(x, r[l], gx[l], gy[l], gz[l], f[l], col[l]);
    for (int l = 0; l < L; l++) {
      float w = (1.0f - rgba[l][3]) * col[l][3];
      rgba[l][0] += w * col[l][0];
      rgba[l][1] += w * col[l][1];
      rgba[l][2] += w * col[l][2];
      rgba[l][3] += w;
      term |= rgba[l][3] >= thr;
    }
    n++;
  }
#undef RF__CELL_AT
  for (int l = 0; l < L; l++) {
    for (int c = 0; c < 4; c++) r[l]->rgba[c] = rgba[l][c];
    r[l]->k += n;
    done[l] = rgba[l][3] >= thr;
  }
  return (uint32_t)(n * L);
}

uint32_t rf__sample_lanes(const rf__ctx *x, const rf_cell_ref *cell, rf__ray *const *r,
                          int *done) {
  if (x->s->shading) RF__BY_TYPE(lanes_span, cell, 1, x, cell, r, done)
  RF__BY_TYPE(lanes_span, cell, 0, x, cell, r, done)
}

/* Four rays at a time in lockstep for as long as the shortest lasts, a lane
 * refilled from the batch when it leaves the cell; the rest one by one. */
uint64_t rf__rays_lanes(const rf__ctx *x, const rf_cell_ref *cell, rf__ray *const *rays, int64_t n,
                        int *done) {
  rf__ray *lane[RF__LANES];
  int64_t li[RF__LANES], next = 0;
  int nl = 0, d[RF__LANES];
  uint64_t s = 0;
  for (;;) {
    for (; nl < RF__LANES && next < n; nl++, next++) {
      li[nl] = next;
      lane[nl] = rays[next];
    }
    if (nl < RF__LANES) break;
    s += rf__sample_lanes(x, cell, lane, d);
    for (int l = RF__LANES - 1; l >= 0; l--) {
      if (!d[l] && lane[l]->k < lane[l]->kend) continue;
      done[li[l]] = d[l];
      nl--;
      li[l] = li[nl];
      lane[l] = lane[nl];
    }
  }
  for (int l = 0; l < nl; l++) s += rf__sample_cell(x, cell, lane[l], &done[li[l]]);
  return s;
}

/* Two copies of the loop, so the unshaded one carries no gradient code. */
uint32_t rf__sample_cell(const rf__ctx *x, const rf_cell_ref *cell, rf__ray *r, int *done) {
  if (x->s->shading) RF__BY_TYPE(sample_span, cell, 1, x, cell, r, done)
  RF__BY_TYPE(sample_span, cell, 0, x, cell, r, done)
}

static int always(void) { return 1; }

const rf__kernel rf__kernel_scalar = {"scalar", always, rf__rays_lanes, rf__light_rays_one};
