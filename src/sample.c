/* The sampling kernel: trilinear interpolation inside a stored cell, the
 * transfer-function lookup, optional headlight Blinn-Phong shading on the
 * central-difference gradient, and front-to-back emission-absorption
 * compositing with early ray termination. The baselines sample through
 * rf__sample_cell, the ray-front a cell's whole batch through
 * rf__sample_rays (the same operations, lane by lane); the reference caster
 * shares rf__shade_composite and RF__GATHER, so the images agree to the bit. */
#include "engine.h"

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
  float ndl = -(n[0] * (float)r->d[0] + n[1] * (float)r->d[1] + n[2] * (float)r->d[2]) * inv;
  if (ndl < 0) ndl = -ndl;
  float spec = pow_shine(ndl, x->light_shine) * x->light_ks;
  float k = x->light_ka + x->light_kd * ndl;
  for (int c = 0; c < 3; c++) {
    float v = col[c] * k + spec;
    col[c] = v > 1.0f ? 1.0f : v;
  }
}

static inline int composite(const rf__ctx *x, const rf__ray *r, float val, const float *gx,
                            const float *gy, const float *gz, const float f[3], float rgba[4],
                            float thr) {
  float col[4];
  tf_eval(x, val, col);
  if (col[3] <= 0.0f) return 0; /* adds exactly nothing */
  if (gx) shade(x, r, gx, gy, gz, f, col);
  float w = (1.0f - rgba[3]) * col[3];
  rgba[0] += w * col[0];
  rgba[1] += w * col[1];
  rgba[2] += w * col[2];
  rgba[3] += w;
  return rgba[3] >= thr;
}

int rf__shade_composite(const rf__ctx *x, const rf__ray *r, float val, const float *gx,
                        const float *gy, const float *gz, const float f[3], float rgba[4]) {
  return composite(x, r, val, gx, gy, gz, f, rgba, x->s->opacity_threshold);
}

/* The local corner index of fixed-point coordinate u in a cell whose first
 * stored voxel (ghosts included) is at biased index base; only rounding can
 * clamp, and the ghosts leave half a voxel of slack either side. */
static inline int local_index(uint64_t u, int64_t base, int low, int lim) {
  int64_t li = rf__fix_corner(u) - base;
  return (int)(li < low ? low : li > lim ? lim : li);
}

static inline uint32_t sample_span(const rf__ctx *x, const float *cell, rf__ray *r, int *done,
                                   const int shading) {
  const int D = x->g.cell_dim, E = x->g.cell, G = x->g.ghost;
  const ptrdiff_t DD = (ptrdiff_t)D * D;
  int64_t base[3];
  uint64_t u[3];
  for (int a = 0; a < 3; a++) {
    base[a] = (int64_t)r->c[a] * E - G + RF__FIX_BIAS;
    u[a] = rf__fix_at(r, a, r->k);
  }
  const uint64_t du0 = (uint64_t)r->du[0], du1 = (uint64_t)r->du[1], du2 = (uint64_t)r->du[2];
  const float hx = (float)(0.5 * x->inv_sp[0]), hy = (float)(0.5 * x->inv_sp[1]),
              hz = (float)(0.5 * x->inv_sp[2]);
  const int lim = D - 2 - (shading ? 1 : 0), low = shading ? 1 : 0;
  const float thr = x->s->opacity_threshold;
  /* The colour lives in locals, so stores to it cannot alias the cell. */
  float rgba[4] = {r->rgba[0], r->rgba[1], r->rgba[2], r->rgba[3]};
  const int32_t k0 = r->k, kend = r->kend;
  int32_t k = k0;
  *done = 0;
  /* Voxel (i,j,k) relative to the sample's corner, at pointer p. */
#define RF__CELL_AT(i, j, k) p[(i) + (ptrdiff_t)D * (j) + DD * (k)]
  while (k < kend) {
    float f[3] = {rf__fix_frac(u[0]), rf__fix_frac(u[1]), rf__fix_frac(u[2])};
    const float *p = cell + local_index(u[0], base[0], low, lim) +
                     (ptrdiff_t)D * local_index(u[1], base[1], low, lim) +
                     DD * local_index(u[2], base[2], low, lim);
    float v8[8], gx[8], gy[8], gz[8];
    RF__GATHER(RF__CELL_AT, 0, 0, 0, v8, gx, gy, gz, shading, hx, hy, hz);
    u[0] += du0;
    u[1] += du1;
    u[2] += du2;
    k++;
    if (composite(x, r, rf__trilerp(v8, f), shading ? gx : NULL, gy, gz, f, rgba, thr)) {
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
static inline uint32_t lanes_span(const rf__ctx *x, const float *cell, rf__ray *const *r,
                                  int *done, const int shading) {
  enum { L = RF__LANES };
  const int D = x->g.cell_dim, E = x->g.cell, G = x->g.ghost;
  const ptrdiff_t DD = (ptrdiff_t)D * D;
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
      du[a][l] = (uint64_t)r[l]->du[a];
    }
    for (int c = 0; c < 4; c++) rgba[l][c] = r[l]->rgba[c];
    if (r[l]->kend - r[l]->k < m) m = r[l]->kend - r[l]->k;
  }
  int32_t n = 0;
  int term = 0;
#define RF__CELL_AT(i, j, k) p[(i) + (ptrdiff_t)D * (j) + DD * (k)]
  while (n < m && !term) {
    float val[L], f[L][3], col[L][4];
    float gx[L][8], gy[L][8], gz[L][8];
    for (int l = 0; l < L; l++) {
      float v8[8];
      const float *p = cell + local_index(u[0][l], base[0], low, lim) +
                       (ptrdiff_t)D * local_index(u[1][l], base[1], low, lim) +
                       DD * local_index(u[2][l], base[2], low, lim);
      for (int a = 0; a < 3; a++) {
        f[l][a] = rf__fix_frac(u[a][l]);
        u[a][l] += du[a][l];
      }
      RF__GATHER(RF__CELL_AT, 0, 0, 0, v8, gx[l], gy[l], gz[l], shading, hx, hy, hz);
      val[l] = rf__trilerp(v8, f[l]);
    }
    for (int l = 0; l < L; l++) tf_eval(x, val[l], col[l]);
    if (shading)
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

#if defined(__GNUC__) && RF__LANES == 4
/* The unshaded lanes in GCC/Clang vector types: lane l of every vector is
 * ray l. Vector float operations round lane by lane exactly as the scalar
 * ones (no contraction), so the bits are those of lanes_span; transfer
 * function and compositing then run per lane on (r, g, b, a) vectors. */
typedef float v4f __attribute__((vector_size(16)));
typedef int32_t v4i __attribute__((vector_size(16)));

static inline v4f v4_lerp(v4f a, v4f b, v4f t) { return a + t * (b - a); }
/* m ? a : b for a lane mask m (all ones or zero), bitwise. */
static inline v4f v4_sel(v4i m, v4f a, v4f b) { return (v4f)(((v4i)a & m) | ((v4i)b & ~m)); }
static inline v4i v4i_sel(v4i m, v4i a, v4i b) { return (a & m) | (b & ~m); }

static uint32_t lanes_flat(const rf__ctx *x, const float *cell, rf__ray *const *r, int *done) {
  enum { L = 4 };
  const int D = x->g.cell_dim, E = x->g.cell, G = x->g.ghost;
  const ptrdiff_t DD = (ptrdiff_t)D * D;
  const ptrdiff_t off[8] = {0, 1, D, D + 1, DD, DD + 1, DD + D, DD + D + 1};
  const int lim = D - 2;
  const float thr = x->s->opacity_threshold;
  const v4f lo = {x->tf_lo, x->tf_lo, x->tf_lo, x->tf_lo};
  const v4f inv = {x->tf_inv, x->tf_inv, x->tf_inv, x->tf_inv};
  const v4f zero = {0, 0, 0, 0}, one = {1, 1, 1, 1};
  const float top = (float)(RF_TF_TABLE - 1);
  const v4f vtop = {top, top, top, top};
  const v4i imax = {RF_TF_TABLE - 2, RF_TF_TABLE - 2, RF_TF_TABLE - 2, RF_TF_TABLE - 2};
  const float *tab = x->tf_tab;
  int64_t base[3];
  uint64_t u[3][L], du[3][L];
  v4f rgba[L];
  int32_t m = INT32_MAX;
  for (int a = 0; a < 3; a++) base[a] = (int64_t)r[0]->c[a] * E - G + RF__FIX_BIAS;
  for (int l = 0; l < L; l++) {
    for (int a = 0; a < 3; a++) {
      u[a][l] = rf__fix_at(r[l], a, r[l]->k);
      du[a][l] = (uint64_t)r[l]->du[a];
    }
    memcpy(&rgba[l], r[l]->rgba, sizeof rgba[l]);
    if (r[l]->kend - r[l]->k < m) m = r[l]->kend - r[l]->k;
  }
  int32_t n = 0;
  int term = 0;
  while (n < m && !term) {
    const float *p[L];
    v4f f[3], v[8];
    for (int l = 0; l < L; l++)
      p[l] = cell + local_index(u[0][l], base[0], 0, lim) +
             (ptrdiff_t)D * local_index(u[1][l], base[1], 0, lim) +
             DD * local_index(u[2][l], base[2], 0, lim);
    for (int a = 0; a < 3; a++) {
      f[a] = (v4f){rf__fix_frac(u[a][0]), rf__fix_frac(u[a][1]), rf__fix_frac(u[a][2]),
                   rf__fix_frac(u[a][3])};
      for (int l = 0; l < L; l++) u[a][l] += du[a][l];
    }
    for (int c = 0; c < 8; c++) v[c] = (v4f){p[0][off[c]], p[1][off[c]], p[2][off[c]], p[3][off[c]]};
    /* rf__trilerp, lane-wise */
    v4f x00 = v4_lerp(v[0], v[1], f[0]), x10 = v4_lerp(v[2], v[3], f[0]);
    v4f x01 = v4_lerp(v[4], v[5], f[0]), x11 = v4_lerp(v[6], v[7], f[0]);
    v4f y0 = v4_lerp(x00, x10, f[1]), y1 = v4_lerp(x01, x11, f[1]);
    v4f val = v4_lerp(y0, y1, f[2]);
    /* tf_eval, lane-wise */
    v4f sv = (val - lo) * inv;
    sv = v4_sel(sv > zero, sv, zero); /* also maps NaN to 0 */
    sv = v4_sel(sv > one, one, sv);
    v4f xf = sv * vtop;
    v4i iv = __builtin_convertvector(xf, v4i);
    iv = v4i_sel(iv > imax, imax, iv);
    v4f fr = xf - __builtin_convertvector(iv, v4f);
    for (int l = 0; l < L; l++) {
      const float *ta = tab + 4 * iv[l];
      v4f a, b;
      memcpy(&a, ta, sizeof a);
      memcpy(&b, ta + 4, sizeof b);
      v4f frl = {fr[l], fr[l], fr[l], fr[l]};
      v4f col = a + frl * (b - a);
      float w = (1.0f - rgba[l][3]) * col[3];
      col[3] = 1.0f; /* so the alpha lane adds w itself */
      v4f wv = {w, w, w, w};
      rgba[l] += wv * col;
      term |= rgba[l][3] >= thr;
    }
    n++;
  }
  for (int l = 0; l < L; l++) {
    memcpy(r[l]->rgba, &rgba[l], sizeof rgba[l]);
    r[l]->k += n;
    done[l] = rgba[l][3] >= thr;
  }
  return (uint32_t)(n * L);
}
#define RF__LANES_FLAT(x, cell, r, done) lanes_flat(x, cell, r, done)
#else
#define RF__LANES_FLAT(x, cell, r, done) lanes_span(x, cell, r, done, 0)
#endif

#if defined(__SSE2__) && defined(__GNUC__) && RF__LANES == 4
#include <emmintrin.h>
/* ---- the batch kernel: a cell's rays through four SSE2 lanes ----
 * Structure of arrays: register lane l is one ray throughout, with the
 * one-ray kernel's operations in its order, so the same bits. What makes it
 * fast:
 *  - a lane that leaves the cell or terminates takes the batch's next ray,
 *    so the lanes stay full for the whole cell (rays_sse2);
 *  - positions are kept relative to the cell's first stored voxel, so the
 *    high word of the fixed-point value is the local corner index; a span's
 *    first and last samples are checked against the cell once (the position
 *    is linear in k, exactly), so no sample needs a clamp;
 *  - the corner offset i + D j + D^2 k is one pmaddwd (when D^2 < 2^15);
 *  - the eight corners arrive as four 8-byte pairs (x, x+1) per ray, two
 *    rays per register, split into even/odd corners with one shuffle each;
 *    each ray's colour is interpolated between its two table entries and
 *    the four transposed into four-ray registers;
 *  - values and table positions of a chunk of samples first (independent
 *    work), then the compositing chain;
 *  - shading from the cell's gradient field, computed once per batch.
 * A ray whose span would need a clamp is sampled by rf__sample_cell. */
static inline __m128 pair2(const float *a, const float *b) {
  __m128 v = _mm_castsi128_ps(_mm_loadl_epi64((const __m128i *)(const void *)a));
  return _mm_loadh_pi(v, (const __m64 *)(const void *)b);
}
static inline __m128 even4(__m128 a, __m128 b) { return _mm_shuffle_ps(a, b, _MM_SHUFFLE(2, 0, 2, 0)); }
static inline __m128 odd4(__m128 a, __m128 b) { return _mm_shuffle_ps(a, b, _MM_SHUFFLE(3, 1, 3, 1)); }
static inline __m128 lerp4(__m128 a, __m128 b, __m128 t) {
  return _mm_add_ps(a, _mm_mul_ps(t, _mm_sub_ps(b, a)));
}

/* A span of last + 1 samples from local fixed-point coordinate u, stepping
 * du, keeps its corner in [low, lim] (as unsigned values: a negative one
 * wraps to huge). */
static inline int span_inside(uint64_t u, uint64_t du, int32_t last, int low, int lim) {
  const uint64_t top = (uint64_t)(lim - low + 1) << RF__FIX_BITS;
  u -= (uint64_t)low << RF__FIX_BITS;
  return u < top && u + (uint64_t)last * du < top;
}

/* The central-difference gradient of the voxels [lo, hi] per axis (within
 * 1 .. D-2, where a shaded sample's corners can be), as RF__GATHER computes
 * it per corner: the same subtraction and product, so the same bits. g holds
 * 3 D^3 floats (x, y, z planes). */
static void grad_field(const rf__ctx *x, const float *cell, float *g, const int lo[3],
                       const int hi[3]) {
  const int D = x->g.cell_dim;
  const ptrdiff_t DD = (ptrdiff_t)D * D, V = DD * D;
  const float hx = (float)(0.5 * x->inv_sp[0]), hy = (float)(0.5 * x->inv_sp[1]),
              hz = (float)(0.5 * x->inv_sp[2]);
  const __m128 vx = _mm_set1_ps(hx), vy = _mm_set1_ps(hy), vz = _mm_set1_ps(hz);
  for (int k = lo[2]; k <= hi[2]; k++)
    for (int j = lo[1]; j <= hi[1]; j++) {
      const ptrdiff_t o = DD * k + (ptrdiff_t)D * j;
      const float *c = cell + o;
      float *gx = g + o, *gy = g + V + o, *gz = g + 2 * V + o;
      int i = lo[0];
      for (; i + 4 <= hi[0] + 1; i += 4) {
        _mm_storeu_ps(gx + i, _mm_mul_ps(_mm_sub_ps(_mm_loadu_ps(c + i + 1), _mm_loadu_ps(c + i - 1)), vx));
        _mm_storeu_ps(gy + i, _mm_mul_ps(_mm_sub_ps(_mm_loadu_ps(c + i + D), _mm_loadu_ps(c + i - D)), vy));
        _mm_storeu_ps(gz + i, _mm_mul_ps(_mm_sub_ps(_mm_loadu_ps(c + i + DD), _mm_loadu_ps(c + i - DD)), vz));
      }
      for (; i <= hi[0]; i++) {
        gx[i] = (c[i + 1] - c[i - 1]) * hx;
        gy[i] = (c[i + D] - c[i - D]) * hy;
        gz[i] = (c[i + DD] - c[i - DD]) * hz;
      }
    }
}

/* Lanes kept in memory between runs: local fixed-point positions and steps,
 * colours (acc[channel][lane]), samples left in the cell and taken so far,
 * and which ray of the batch each lane holds. */
typedef struct lane_state {
  uint64_t u[3][4], du[3][4];
  float acc[4][4];
  float dir[3][4]; /* the rays' directions (shading) */
  int32_t rem[4], taken[4];
  int64_t who[4];
  int active; /* bit l: lane l holds a ray */
} lane_state;

typedef struct batch {
  const rf__ctx *x;
  const float *cell;
  rf__ray *const *rays;
  int64_t n, next;
  int *done;
  uint64_t base[3]; /* the cell's first stored voxel, fixed-point */
  int low, lim;      /* corner range: [0, D-2], shaded [1, D-3] */
  uint64_t samples;
  const float *grad; /* shading: grad_field of the cell */
} batch;

/* Put the next ray of the batch that the fast lanes can take into lane l;
 * a ray whose span would need a clamp is sampled alone right away. */
static void lane_fill(batch *b, lane_state *ls, int l) {
  while (b->next < b->n) {
    int64_t i = b->next++;
    rf__ray *r = b->rays[i];
    int32_t m = r->kend - r->k;
    uint64_t u[3];
    int inside = m > 0;
    for (int a = 0; a < 3 && inside; a++) {
      u[a] = rf__fix_at(r, a, r->k) - b->base[a];
      inside = span_inside(u[a], (uint64_t)r->du[a], m - 1, b->low, b->lim);
    }
    if (!inside) {
      b->samples += rf__sample_cell(b->x, b->cell, r, &b->done[i]);
      continue;
    }
    for (int a = 0; a < 3; a++) {
      ls->u[a][l] = u[a];
      ls->du[a][l] = (uint64_t)r->du[a];
      ls->dir[a][l] = (float)r->d[a];
    }
    for (int c = 0; c < 4; c++) ls->acc[c][l] = r->rgba[c];
    ls->rem[l] = m;
    ls->taken[l] = 0;
    ls->who[l] = i;
    ls->active |= 1 << l;
    return;
  }
  /* No ray left: an idle lane at corner (low, low, low), masked out. */
  for (int a = 0; a < 3; a++) {
    ls->u[a][l] = (uint64_t)b->low << RF__FIX_BITS;
    ls->du[a][l] = 0;
    ls->dir[a][l] = 0.0f;
  }
  for (int c = 0; c < 4; c++) ls->acc[c][l] = 0.0f;
  ls->rem[l] = INT32_MAX;
  ls->active &= ~(1 << l);
}

/* Run the active lanes in lockstep until one leaves the cell or one
 * terminates; returns the iterations taken, sets *term_mask to the lanes
 * that reached the threshold and *taken to the lane-samples. Idle lanes
 * compute on a valid corner and are ignored. shade: with shading. */
static inline __attribute__((always_inline)) int32_t
lanes_run_t(const batch *b, lane_state *ls, int *term_mask, uint64_t *taken, const int shade) {
  enum { L = 4, CH = 16 };
  const rf__ctx *x = b->x;
  const float *cell = b->cell;
  const int D = x->g.cell_dim;
  const ptrdiff_t DD = (ptrdiff_t)D * D;
  int32_t m = INT32_MAX;
  for (int l = 0; l < L; l++)
    if (ls->rem[l] < m) m = ls->rem[l];
  uint64_t u[3][L], du[3][L];
  memcpy(u, ls->u, sizeof u);
  memcpy(du, ls->du, sizeof du);
  __m128i U[3][2], DU[3][2];
  for (int a = 0; a < 3; a++)
    for (int h = 0; h < 2; h++) {
      U[a][h] = _mm_loadu_si128((const __m128i *)(const void *)&ls->u[a][2 * h]);
      DU[a][h] = _mm_loadu_si128((const __m128i *)(const void *)&ls->du[a][2 * h]);
    }
  const __m128 f24 = _mm_set1_ps(0x1p-24f), lo = _mm_set1_ps(x->tf_lo),
               inv = _mm_set1_ps(x->tf_inv), zero = _mm_setzero_ps(), one = _mm_set1_ps(1.0f),
               top = _mm_set1_ps((float)(RF_TF_TABLE - 1)), thr = _mm_set1_ps(x->s->opacity_threshold);
  const __m128i imax = _mm_set1_epi32(RF_TF_TABLE - 2);
  const float *tab = x->tf_tab;
  const ptrdiff_t off[4] = {0, D, DD, DD + D};
  const int madd = DD < 32768; /* corner offsets fit pmaddwd's 16-bit words */
  const __m128i dmul = _mm_set1_epi32(D | (int)(DD << 16));
  const ptrdiff_t V = DD * D;
  const float *gx = b->grad, *gy = gx + V, *gz = gy + V;
  const __m128 DX = _mm_loadu_ps(ls->dir[0]), DY = _mm_loadu_ps(ls->dir[1]),
               DZ = _mm_loadu_ps(ls->dir[2]), eps = _mm_set1_ps(1e-12f),
               sign = _mm_set1_ps(-0.0f), ka = _mm_set1_ps(x->light_ka),
               kd = _mm_set1_ps(x->light_kd), ks = _mm_set1_ps(x->light_ks);
  const int shine = shade ? (int)x->light_shine : 0;
  __m128 AR = _mm_loadu_ps(ls->acc[0]), AG = _mm_loadu_ps(ls->acc[1]), AB = _mm_loadu_ps(ls->acc[2]),
         AA = _mm_loadu_ps(ls->acc[3]);
  int32_t n = 0;
  int term = 0;
  /* Chunks of CH samples: first every sample's value and table position
   * (independent work, pipelined), then the compositing chain. Samples
   * past a termination are computed and dropped. */
  /* chunks grow from 4: a ray that terminates early wastes little */
  for (int ch = 4; n < m && !term; ch = ch < CH ? 2 * ch : CH) {
    const int cnt = m - n < ch ? m - n : ch;
    __m128 frs[CH];
    int32_t tis[CH][L];
    __m128 g0s[CH], g1s[CH], g2s[CH]; /* shading only */
    for (int j = 0; j < cnt; j++) {
      __m128 f[3];
      __m128i Up[3][2];
      for (int a = 0; a < 3; a++) {
        Up[a][0] = U[a][0];
        Up[a][1] = U[a][1];
        __m128i low = _mm_castps_si128(even4(_mm_castsi128_ps(U[a][0]), _mm_castsi128_ps(U[a][1])));
        f[a] = _mm_mul_ps(_mm_cvtepi32_ps(_mm_srli_epi32(low, 8)), f24);
        U[a][0] = _mm_add_epi64(U[a][0], DU[a][0]);
        U[a][1] = _mm_add_epi64(U[a][1], DU[a][1]);
      }
      const float *q[L];
      if (madd) { /* i + D j + D^2 k in one pmaddwd (the high words of U) */
        __m128i hi[3];
        for (int a = 0; a < 3; a++)
          hi[a] = _mm_castps_si128(odd4(_mm_castsi128_ps(Up[a][0]), _mm_castsi128_ps(Up[a][1])));
        __m128i yz = _mm_or_si128(hi[1], _mm_slli_epi32(hi[2], 16));
        int32_t ix[L];
        _mm_storeu_si128((__m128i *)(void *)ix, _mm_add_epi32(hi[0], _mm_madd_epi16(yz, dmul)));
        for (int l = 0; l < L; l++) q[l] = cell + ix[l];
      } else {
        for (int l = 0; l < L; l++)
          q[l] = cell + (ptrdiff_t)(u[0][l] >> RF__FIX_BITS) +
                 (ptrdiff_t)D * (ptrdiff_t)(u[1][l] >> RF__FIX_BITS) +
                 DD * (ptrdiff_t)(u[2][l] >> RF__FIX_BITS);
      }
      if (!madd)
        for (int l = 0; l < L; l++)
          for (int a = 0; a < 3; a++) u[a][l] += du[a][l];
      __m128 v[8];
      for (int c = 0; c < 4; c++) {
        __m128 a01 = pair2(q[0] + off[c], q[1] + off[c]), a23 = pair2(q[2] + off[c], q[3] + off[c]);
        v[2 * c] = even4(a01, a23);
        v[2 * c + 1] = odd4(a01, a23);
      }
      /* rf__trilerp */
      __m128 x00 = lerp4(v[0], v[1], f[0]), x10 = lerp4(v[2], v[3], f[0]);
      __m128 x01 = lerp4(v[4], v[5], f[0]), x11 = lerp4(v[6], v[7], f[0]);
      __m128 y0 = lerp4(x00, x10, f[1]), y1 = lerp4(x01, x11, f[1]);
      frs[j] = lerp4(y0, y1, f[2]);
      if (shade) { /* the corner gradients, interpolated the same way */
        const float *gp[3] = {gx, gy, gz};
        __m128 gi[3];
        for (int a = 0; a < 3; a++) {
          const ptrdiff_t o0 = q[0] - cell, o1 = q[1] - cell, o2 = q[2] - cell, o3 = q[3] - cell;
          const float *pa = gp[a];
          __m128 w[8];
          for (int c = 0; c < 4; c++) {
            __m128 a01 = pair2(pa + o0 + off[c], pa + o1 + off[c]),
                   a23 = pair2(pa + o2 + off[c], pa + o3 + off[c]);
            w[2 * c] = even4(a01, a23);
            w[2 * c + 1] = odd4(a01, a23);
          }
          __m128 g00 = lerp4(w[0], w[1], f[0]), g10 = lerp4(w[2], w[3], f[0]);
          __m128 g01 = lerp4(w[4], w[5], f[0]), g11 = lerp4(w[6], w[7], f[0]);
          gi[a] = lerp4(lerp4(g00, g10, f[1]), lerp4(g01, g11, f[1]), f[2]);
        }
        g0s[j] = gi[0];
        g1s[j] = gi[1];
        g2s[j] = gi[2];
      }
    }
    for (int j = 0; j < cnt; j++) {
      /* tf_eval's position: maxps returns its second operand for NaN, so
       * NaN maps to 0 */
      __m128 sv = _mm_min_ps(_mm_max_ps(_mm_mul_ps(_mm_sub_ps(frs[j], lo), inv), zero), one);
      __m128 xf = _mm_mul_ps(sv, top);
      __m128i iv = _mm_cvttps_epi32(xf);
      iv = _mm_add_epi32(iv, _mm_cmpgt_epi32(iv, imax)); /* iv <= imax + 1 */
      frs[j] = _mm_sub_ps(xf, _mm_cvtepi32_ps(iv));
      _mm_storeu_si128((__m128i *)(void *)tis[j], _mm_slli_epi32(iv, 2));
    }
    int j = 0;
    while (j < cnt) {
      const float *t0 = tab + tis[j][0], *t1 = tab + tis[j][1], *t2 = tab + tis[j][2],
                  *t3 = tab + tis[j][3];
      /* each ray's (r, g, b, a) lerp between its two entries, then a 4x4
       * transpose to four-ray registers */
      const __m128 fr = frs[j];
      __m128 cr = lerp4(_mm_loadu_ps(t0), _mm_loadu_ps(t0 + 4), _mm_shuffle_ps(fr, fr, 0x00));
      __m128 cg = lerp4(_mm_loadu_ps(t1), _mm_loadu_ps(t1 + 4), _mm_shuffle_ps(fr, fr, 0x55));
      __m128 cb = lerp4(_mm_loadu_ps(t2), _mm_loadu_ps(t2 + 4), _mm_shuffle_ps(fr, fr, 0xaa));
      __m128 ca = lerp4(_mm_loadu_ps(t3), _mm_loadu_ps(t3 + 4), _mm_shuffle_ps(fr, fr, 0xff));
      _MM_TRANSPOSE4_PS(cr, cg, cb, ca);
      if (shade) { /* shade(), lane-wise; only where it runs: opaque, not flat */
        const __m128 n0 = g0s[j], n1 = g1s[j], n2 = g2s[j];
        __m128 nn = _mm_add_ps(_mm_add_ps(_mm_mul_ps(n0, n0), _mm_mul_ps(n1, n1)), _mm_mul_ps(n2, n2));
        __m128 ok = _mm_and_ps(_mm_cmpgt_ps(nn, eps), _mm_cmpgt_ps(ca, zero));
        __m128 invn = _mm_div_ps(one, _mm_sqrt_ps(nn));
        __m128 dot = _mm_add_ps(_mm_add_ps(_mm_mul_ps(n0, DX), _mm_mul_ps(n1, DY)), _mm_mul_ps(n2, DZ));
        __m128 ndl = _mm_mul_ps(_mm_xor_ps(dot, sign), invn);
        __m128 neg = _mm_cmplt_ps(ndl, zero);
        ndl = _mm_or_ps(_mm_and_ps(neg, _mm_xor_ps(ndl, sign)), _mm_andnot_ps(neg, ndl));
        __m128 pw = one, pp = ndl; /* pow_shine's squarings */
        for (int e = shine; e; e >>= 1) {
          if (e & 1) pw = _mm_mul_ps(pw, pp);
          pp = _mm_mul_ps(pp, pp);
        }
        __m128 spec = _mm_mul_ps(pw, ks), kk = _mm_add_ps(ka, _mm_mul_ps(kd, ndl));
        __m128 *cc[3] = {&cr, &cg, &cb};
        for (int c = 0; c < 3; c++) {
          __m128 v = _mm_add_ps(_mm_mul_ps(*cc[c], kk), spec);
          __m128 big = _mm_cmpgt_ps(v, one);
          v = _mm_or_ps(_mm_and_ps(big, one), _mm_andnot_ps(big, v));
          *cc[c] = _mm_or_ps(_mm_and_ps(ok, v), _mm_andnot_ps(ok, *cc[c]));
        }
      }
      /* composite */
      __m128 w = _mm_mul_ps(_mm_sub_ps(one, AA), ca);
      AR = _mm_add_ps(AR, _mm_mul_ps(w, cr));
      AG = _mm_add_ps(AG, _mm_mul_ps(w, cg));
      AB = _mm_add_ps(AB, _mm_mul_ps(w, cb));
      AA = _mm_add_ps(AA, w);
      j++;
      if ((term = _mm_movemask_ps(_mm_cmpge_ps(AA, thr)) & ls->active)) break;
    }
    /* the positions ran cnt samples ahead: wind back to n + j */
    if (!madd) {
      if (j < cnt)
        for (int l = 0; l < L; l++)
          for (int a = 0; a < 3; a++) u[a][l] -= (uint64_t)(cnt - j) * du[a][l];
    } else if (j < cnt) {
      for (int a = 0; a < 3; a++)
        for (int h = 0; h < 2; h++) {
          __m128i back = _mm_set_epi64x((long long)((uint64_t)(cnt - j) * du[a][2 * h + 1]),
                                        (long long)((uint64_t)(cnt - j) * du[a][2 * h]));
          U[a][h] = _mm_sub_epi64(U[a][h], back);
        }
    }
    n += j;
  }
  if (!madd)
    memcpy(ls->u, u, sizeof u);
  else
    for (int a = 0; a < 3; a++)
      for (int h = 0; h < 2; h++) _mm_storeu_si128((__m128i *)(void *)&ls->u[a][2 * h], U[a][h]);
  _mm_storeu_ps(ls->acc[0], AR);
  _mm_storeu_ps(ls->acc[1], AG);
  _mm_storeu_ps(ls->acc[2], AB);
  _mm_storeu_ps(ls->acc[3], AA);
  *term_mask = term;
  *taken = (uint64_t)n * (uint64_t)__builtin_popcount((unsigned)ls->active);
  return n;
}

static int32_t lanes_run(const batch *b, lane_state *ls, int *term_mask, uint64_t *taken) {
  return lanes_run_t(b, ls, term_mask, taken, 0);
}
static int32_t lanes_run_shade(const batch *b, lane_state *ls, int *term_mask, uint64_t *taken) {
  return lanes_run_t(b, ls, term_mask, taken, 1);
}
#if defined(__x86_64__) && defined(__GNUC__)
/* The same code compiled for AVX2 (VEX three-operand encoding, no FMA: the
 * arithmetic and so the bits are the same), chosen at run time. */
__attribute__((target("avx2"))) static int32_t lanes_run_avx2(const batch *b, lane_state *ls,
                                                              int *term_mask, uint64_t *taken) {
  return lanes_run_t(b, ls, term_mask, taken, 0);
}
__attribute__((target("avx2"))) static int32_t lanes_run_shade_avx2(const batch *b, lane_state *ls,
                                                                    int *term_mask, uint64_t *taken) {
  return lanes_run_t(b, ls, term_mask, taken, 1);
}
#define RF__HAVE_AVX2_LANES 1
#else
#define lanes_run_avx2 lanes_run
#define lanes_run_shade_avx2 lanes_run_shade
#endif

/* Every ray of the batch through the fast lanes: a lane that leaves the
 * cell or terminates hands its ray back and takes the next one, so the
 * lanes stay full for the whole cell. */
static uint64_t rays_sse2(const rf__ctx *x, const float *cell, rf__ray *const *rays, int64_t n,
                          int *done, const int shade) {
  enum { L = 4 };
  batch b = {x, cell, rays, n, 0, done, {0, 0, 0}, shade, x->g.cell_dim - 2 - shade, 0, NULL};
  for (int a = 0; a < 3; a++)
    b.base[a] = (uint64_t)((int64_t)rays[0]->c[a] * x->g.cell - x->g.ghost + RF__FIX_BIAS)
                << RF__FIX_BITS;
  if (shade) { /* gradients once per voxel, not eight times per sample */
    int lo[3] = {x->g.cell_dim, x->g.cell_dim, x->g.cell_dim}, hi[3] = {0, 0, 0};
    for (int64_t i = 0; i < n; i++) { /* the corners the batch's spans cover */
      const rf__ray *r = rays[i];
      if (r->kend <= r->k) continue;
      for (int a = 0; a < 3; a++) {
        int64_t c0 = (int64_t)((rf__fix_at(r, a, r->k) - b.base[a]) >> RF__FIX_BITS),
                c1 = (int64_t)((rf__fix_at(r, a, r->kend - 1) - b.base[a]) >> RF__FIX_BITS);
        if (c0 > c1) {
          int64_t t = c0;
          c0 = c1;
          c1 = t;
        }
        if (c0 < lo[a]) lo[a] = (int)(c0 < 1 ? 1 : c0);
        if (c1 + 1 > hi[a]) hi[a] = (int)(c1 + 1 > x->g.cell_dim - 2 ? x->g.cell_dim - 2 : c1 + 1);
      }
    }
    grad_field(x, cell, x->grad, lo, hi);
    b.grad = x->grad;
  }
  int avx2 = 0;
#ifdef RF__HAVE_AVX2_LANES
  avx2 = __builtin_cpu_supports("avx2");
#endif
  int32_t (*run)(const batch *, lane_state *, int *, uint64_t *) =
      shade ? (avx2 ? lanes_run_shade_avx2 : lanes_run_shade) : avx2 ? lanes_run_avx2 : lanes_run;
  lane_state ls;
  ls.active = 0;
  for (int l = 0; l < L; l++) lane_fill(&b, &ls, l);
  const float thr = x->s->opacity_threshold;
  while (ls.active) {
    int term = 0, act = ls.active;
    uint64_t taken = 0;
    int32_t t = run(&b, &ls, &term, &taken);
    b.samples += taken;
    for (int l = 0; l < L; l++) {
      if (!(act & (1 << l))) continue;
      ls.rem[l] -= t;
      ls.taken[l] += t;
      if (ls.rem[l] > 0 && !(term & (1 << l))) continue;
      rf__ray *r = rays[ls.who[l]];
      for (int c = 0; c < 4; c++) r->rgba[c] = ls.acc[c][l];
      r->k += ls.taken[l];
      done[ls.who[l]] = r->rgba[3] >= thr;
      lane_fill(&b, &ls, l);
    }
  }
  return b.samples;
}
#define RF__RAYS_FLAT(x, cell, rays, n, done) rays_sse2(x, cell, rays, n, done, 0)
/* Shaded lanes need the gradient buffer and an integral shininess (powf
 * has no lane-wise twin with the same bits), and a cell with some work: the
 * gradient field of the batch's box costs about what a hundred scalar shaded
 * samples do (measured break-even; the threshold is D^3 / 64). */
static int shade_fast(const rf__ctx *x, rf__ray *const *rays, int64_t n) {
  int e = (int)x->light_shine;
  if (!x->grad || (float)e != x->light_shine || e < 0 || e > 64) return 0;
  uint64_t work = 0;
  for (int64_t i = 0; i < n; i++) work += (uint64_t)(rays[i]->kend - rays[i]->k);
  return work >= x->g.cell_values / 64;
}
#define RF__RAYS_SHADED(x, cell, rays, n, done) \
  (shade_fast(x, rays, n) ? rays_sse2(x, cell, rays, n, done, 1) : rays_lanes(x, cell, rays, n, done))
#endif

uint32_t rf__sample_lanes(const rf__ctx *x, const float *cell, rf__ray *const *r, int *done) {
  return x->s->shading ? lanes_span(x, cell, r, done, 1) : RF__LANES_FLAT(x, cell, r, done);
}

/* Four rays at a time in lockstep for as long as the shortest lasts, a lane
 * refilled from the batch when it leaves the cell; the rest one by one. */
static uint64_t rays_lanes(const rf__ctx *x, const float *cell, rf__ray *const *rays, int64_t n,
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

uint64_t rf__sample_rays(const rf__ctx *x, const float *cell, rf__ray *const *rays, int64_t n,
                         int *done) {
  if (n <= 0) return 0;
#ifdef RF__RAYS_FLAT
  if (!x->s->shading) return RF__RAYS_FLAT(x, cell, rays, n, done);
  return RF__RAYS_SHADED(x, cell, rays, n, done);
#endif
  return rays_lanes(x, cell, rays, n, done);
}

/* Two copies of the loop, so the unshaded one carries no gradient code. */
uint32_t rf__sample_cell(const rf__ctx *x, const float *cell, rf__ray *r, int *done) {
  return x->s->shading ? sample_span(x, cell, r, done, 1) : sample_span(x, cell, r, done, 0);
}
