/* The four-lane batch kernel of x86, as one body that sse2.c compiles for
 * the baseline (SSE2) and avx2.c for AVX2. The includer defines
 * RF__LANES_TARGET, a function attribute naming the instruction set (or
 * nothing), and gets lanes_sample_rays, an rf__sample_rays_fn. Only the
 * lane loop (lanes_run and its helpers, where the time goes) and the
 * gradient field take the attribute; the per-batch and per-ray work around
 * them stays baseline code (compiled for AVX2 as well it measured no
 * faster).
 *
 * Four SSE2 lanes, structure of arrays: register lane l is one ray
 * throughout, with the one-ray kernel's operations in its order, so the
 * same bits under either encoding (the AVX2 build uses the VEX three-operand
 * forms of the same instructions; no FMA, so no rounding changes). What
 * makes it fast:
 *  - a lane that leaves the cell or terminates takes the batch's next ray,
 *    so the lanes stay full for the whole cell (lanes_rays); one that
 *    terminates inside a chunk waits for the chunk's end, so the others'
 *    computed samples are not thrown away and computed again;
 *  - positions are kept relative to the cell's first stored voxel, so the
 *    high word of the fixed-point value is the local corner index; a span's
 *    first and last samples are checked against the cell once (the position
 *    is linear in k, exactly), so no sample needs a clamp;
 *  - the corner offset i + RS j + PS k comes from each lane's position in
 *    general registers, integer work that runs beside the vector lanes';
 *  - the eight corners arrive as four 8-byte pairs (x, x+1) per ray, two
 *    rays per register, split into even/odd corners with one shuffle each;
 *    each ray's colour is interpolated between its two table entries and
 *    the four transposed into four-ray registers;
 *  - values and table positions of a chunk of samples first (independent
 *    work), then the compositing chain;
 *  - shading from the cell's gradient field, computed once per batch (with
 *    RF__LANES_WIDE, the AVX2 and AVX-512 builds, eight voxels at a time).
 * A ray whose span would need a clamp is sampled by rf__sample_cell. */
#ifndef RAYFRONT_KERNEL_X86_LANES_H
#define RAYFRONT_KERNEL_X86_LANES_H

#include <emmintrin.h>
#ifdef RF__LANES_WIDE
#include <immintrin.h>
#endif

#include "kernel/common.h"

#ifndef RF__LANES_TARGET
#error "define RF__LANES_TARGET before including kernel/x86_lanes.h"
#endif
/* the lane loop's functions */
#define RF__LANES_FN static RF__LANES_TARGET

RF__LANES_FN inline __m128 pair2(const float *a, const float *b) {
  __m128 v = _mm_castsi128_ps(_mm_loadl_epi64((const __m128i *)(const void *)a));
  return _mm_loadh_pi(v, (const __m64 *)(const void *)b);
}
RF__LANES_FN inline __m128 even4(__m128 a, __m128 b) { return _mm_shuffle_ps(a, b, _MM_SHUFFLE(2, 0, 2, 0)); }
RF__LANES_FN inline __m128 odd4(__m128 a, __m128 b) { return _mm_shuffle_ps(a, b, _MM_SHUFFLE(3, 1, 3, 1)); }
RF__LANES_FN inline __m128 lerp4(__m128 a, __m128 b, __m128 t) {
  return _mm_add_ps(a, _mm_mul_ps(t, _mm_sub_ps(b, a)));
}
/* Lane l of a where bit l of lanes is set, else of b. */
RF__LANES_FN inline __m128 pick4(int lanes, __m128 a, __m128 b) {
  const __m128 m = _mm_castsi128_ps(_mm_cmpgt_epi32(
      _mm_and_si128(_mm_set1_epi32(lanes), _mm_setr_epi32(1, 2, 4, 8)), _mm_setzero_si128()));
  return _mm_or_ps(_mm_and_ps(m, a), _mm_andnot_ps(m, b));
}

/* Four consecutive voxels of type dt at p, as floats (exact); baseline code
 * (grad_field). */
static inline __attribute__((always_inline)) __m128 load4(const void *p, const int dt) {
  const __m128i z = _mm_setzero_si128();
  if (dt == RF_DTYPE_FLOAT32) return _mm_loadu_ps((const float *)p);
  if (dt == RF_DTYPE_UINT8) {
    uint32_t w;
    memcpy(&w, p, 4);
    __m128i v = _mm_unpacklo_epi8(_mm_cvtsi32_si128((int)w), z);
    return _mm_cvtepi32_ps(_mm_unpacklo_epi16(v, z));
  }
  __m128i v = _mm_loadl_epi64((const __m128i *)p);
  if (dt == RF_DTYPE_UINT16) return _mm_cvtepi32_ps(_mm_unpacklo_epi16(v, z));
  return _mm_cvtepi32_ps(_mm_srai_epi32(_mm_unpacklo_epi16(v, v), 16)); /* int16 */
}

/* The voxel pairs (x, x+1) at offsets o[0..3] of cell data c, as the x
 * corners (*ev) and the x+1 corners (*od) of four rays. */
RF__LANES_FN inline __attribute__((always_inline)) void
pairs4(const void *c, const int dt, const ptrdiff_t o[4], __m128 *ev, __m128 *od) {
  if (dt == RF_DTYPE_FLOAT32) {
    const float *f = (const float *)c;
    __m128 a01 = pair2(f + o[0], f + o[1]), a23 = pair2(f + o[2], f + o[3]);
    *ev = even4(a01, a23);
    *od = odd4(a01, a23);
    return;
  }
  __m128i w;
  if (dt == RF_DTYPE_UINT8) {
    const uint8_t *b = (const uint8_t *)c;
    uint16_t q0, q1, q2, q3;
    memcpy(&q0, b + o[0], 2);
    memcpy(&q1, b + o[1], 2);
    memcpy(&q2, b + o[2], 2);
    memcpy(&q3, b + o[3], 2);
    /* each pair into the low word of its lane (pinsrw from memory) */
    w = _mm_insert_epi16(_mm_setzero_si128(), q0, 0);
    w = _mm_insert_epi16(w, q1, 2);
    w = _mm_insert_epi16(w, q2, 4);
    w = _mm_insert_epi16(w, q3, 6);
    *ev = _mm_cvtepi32_ps(_mm_and_si128(w, _mm_set1_epi32(0xff)));
    *od = _mm_cvtepi32_ps(_mm_srli_epi32(w, 8));
    return;
  }
  const uint16_t *h = (const uint16_t *)c;
  uint32_t q0, q1, q2, q3;
  memcpy(&q0, h + o[0], 4);
  memcpy(&q1, h + o[1], 4);
  memcpy(&q2, h + o[2], 4);
  memcpy(&q3, h + o[3], 4);
  w = _mm_set_epi32((int)q3, (int)q2, (int)q1, (int)q0);
  if (dt == RF_DTYPE_UINT16) {
    *ev = _mm_cvtepi32_ps(_mm_and_si128(w, _mm_set1_epi32(0xffff)));
    *od = _mm_cvtepi32_ps(_mm_srli_epi32(w, 16));
  } else { /* int16 */
    *ev = _mm_cvtepi32_ps(_mm_srai_epi32(_mm_slli_epi32(w, 16), 16));
    *od = _mm_cvtepi32_ps(_mm_srai_epi32(w, 16));
  }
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
 * 3 D^3 floats (x, y, z planes), packed whatever the cell's layout.
 *
 * With the cell's block mask (x->cell_mask), only the voxels a sample with
 * some opacity can read: a sample's lower corner lies in a block, its
 * corners in that block widened by one voxel up, and a sample in an empty
 * block has zero opacity, so the lanes neither shade it nor let its
 * (stale) gradient reach a bit. A row (j, k) is needed by the blocks
 * (bx, by, bz) with by = j / B or, for j = B by', by' - 1 (the same in z);
 * a run of needed blocks [b0, b1] on x needs voxels [B b0, B b1 + B]. */
static inline uint32_t mask_bits(const uint64_t *m, int p, int nb) {
  uint64_t w = m[p >> 6] >> (p & 63);
  if ((p & 63) + nb > 64) w |= m[(p >> 6) + 1] << (64 - (p & 63));
  return (uint32_t)w & ((1u << nb) - 1u);
}

#ifdef RF__LANES_WIDE
/* Eight consecutive voxels of type dt at p, as floats (exact): load4 twice
 * over, in one AVX2 register (the gradient field of the AVX2 and AVX-512
 * variants). */
RF__LANES_FN inline __attribute__((always_inline)) __m256 load8(const void *p, const int dt) {
  if (dt == RF_DTYPE_FLOAT32) return _mm256_loadu_ps((const float *)p);
  if (dt == RF_DTYPE_UINT8)
    return _mm256_cvtepi32_ps(_mm256_cvtepu8_epi32(_mm_loadl_epi64((const __m128i *)p)));
  const __m128i v = _mm_loadu_si128((const __m128i *)p);
  if (dt == RF_DTYPE_UINT16) return _mm256_cvtepi32_ps(_mm256_cvtepu16_epi32(v));
  return _mm256_cvtepi32_ps(_mm256_cvtepi16_epi32(v)); /* int16 */
}
#endif

RF__LANES_FN inline __attribute__((always_inline)) int
grad_field_t(const rf__ctx *x, const rf_cell_ref *cell, float *g, const int *lo, const int *hi,
             const int unused, const int dt) {
  (void)unused;
  enum { B = RF__BLOCK };
  const int D = x->g.cell_dim;
  const ptrdiff_t DD = (ptrdiff_t)D * D, V = DD * D;
  const ptrdiff_t RS = (ptrdiff_t)cell->row_stride, PS = (ptrdiff_t)cell->plane_stride;
  const size_t vs = rf_dtype_size(dt);
  const char *cv = (const char *)cell->data;
  const float hx = (float)(0.5 * x->inv_sp[0]), hy = (float)(0.5 * x->inv_sp[1]),
              hz = (float)(0.5 * x->inv_sp[2]);
  const __m128 vx = _mm_set1_ps(hx), vy = _mm_set1_ps(hy), vz = _mm_set1_ps(hz);
#ifdef RF__LANES_WIDE
  const __m256 wx = _mm256_set1_ps(hx), wy = _mm256_set1_ps(hy), wz = _mm256_set1_ps(hz);
#endif
  const uint64_t *mask = x->cell_mask;
  const int nb = (D + B - 1) / B;
  const uint32_t all = (1u << nb) - 1u;
  for (int k = lo[2]; k <= hi[2]; k++)
    for (int j = lo[1]; j <= hi[1]; j++) {
      const ptrdiff_t o = DD * k + (ptrdiff_t)D * j, co = PS * k + RS * j;
      const char *c = cv + (size_t)co * vs;
      float *gx = g + o, *gy = g + V + o, *gz = g + 2 * V + o;
      uint32_t need = all; /* no mask: every block, one run, the whole row */
      if (mask) {
        const int by1 = j / B, by0 = j % B == 0 && j > 0 ? by1 - 1 : by1;
        const int bz1 = k / B, bz0 = k % B == 0 && k > 0 ? bz1 - 1 : bz1;
        need = 0;
        for (int bz = bz0; bz <= bz1; bz++)
          for (int by = by0; by <= by1; by++) need |= ~mask_bits(mask, nb * (by + nb * bz), nb) & all;
        if (!need) continue;
      }
      while (need) { /* each run of needed blocks */
        const int b0 = __builtin_ctz(need), len = __builtin_ctz(~(need >> b0)),
                  b1 = b0 + len - 1;
        need &= ~(((1u << len) - 1u) << b0);
        const int i0 = B * b0 > lo[0] ? B * b0 : lo[0],
                  i1 = B * b1 + B < hi[0] ? B * b1 + B : hi[0];
        int i = i0;
#define RF__AT(d) (c + (ptrdiff_t)(d) * (ptrdiff_t)vs)
#ifdef RF__LANES_WIDE
        for (; i + 8 <= i1 + 1; i += 8) { /* the same operations, eight voxels at once */
          _mm256_storeu_ps(gx + i, _mm256_mul_ps(_mm256_sub_ps(load8(RF__AT(i + 1), dt), load8(RF__AT(i - 1), dt)), wx));
          _mm256_storeu_ps(gy + i, _mm256_mul_ps(_mm256_sub_ps(load8(RF__AT(i + RS), dt), load8(RF__AT(i - RS), dt)), wy));
          _mm256_storeu_ps(gz + i, _mm256_mul_ps(_mm256_sub_ps(load8(RF__AT(i + PS), dt), load8(RF__AT(i - PS), dt)), wz));
        }
#endif
        for (; i + 4 <= i1 + 1; i += 4) {
          _mm_storeu_ps(gx + i, _mm_mul_ps(_mm_sub_ps(load4(RF__AT(i + 1), dt), load4(RF__AT(i - 1), dt)), vx));
          _mm_storeu_ps(gy + i, _mm_mul_ps(_mm_sub_ps(load4(RF__AT(i + RS), dt), load4(RF__AT(i - RS), dt)), vy));
          _mm_storeu_ps(gz + i, _mm_mul_ps(_mm_sub_ps(load4(RF__AT(i + PS), dt), load4(RF__AT(i - PS), dt)), vz));
        }
#undef RF__AT
        for (; i <= i1; i++) {
          gx[i] = (rf__ld(c, dt, i + 1) - rf__ld(c, dt, i - 1)) * hx;
          gy[i] = (rf__ld(c, dt, i + RS) - rf__ld(c, dt, i - RS)) * hy;
          gz[i] = (rf__ld(c, dt, i + PS) - rf__ld(c, dt, i - PS)) * hz;
        }
      }
    }
  return 0;
}

RF__LANES_FN int grad_field(const rf__ctx *x, const rf_cell_ref *cell, float *g, const int lo[3],
                            const int hi[3]) {
  RF__BY_TYPE(grad_field_t, cell, 0, x, cell, g, lo, hi)
}

/* Lanes kept in memory between runs: local fixed-point positions and steps,
 * colours (acc[channel][lane]), samples left in the cell and taken so far,
 * and which ray of the batch each lane holds. */
typedef struct lane_state {
  uint64_t u[3][4], du[3][4];
  float acc[4][4];
  float dir[3][4]; /* shading: the rays' directions; with the light, their
                    * half vectors (rf__light_half) */
  int32_t rem[4], taken[4];
  int32_t tn[4]; /* lanes_run: the samples a lane that terminated took */
  int64_t who[4];
  int active; /* bit l: lane l holds a ray */
} lane_state;

typedef struct batch {
  const rf__ctx *x;
  const rf_cell_ref *cell;
  rf__ray *const *rays;
  int64_t n, next;
  int *done;
  uint64_t base[3]; /* the cell's first stored voxel, fixed-point */
  int low, lim;      /* corner range: [0, D-2], shaded [1, D-3] */
  uint64_t samples;
  const float *grad; /* shading: grad_field of the cell */
  int lit;           /* the directional light (x->lit) instead of the headlight */
} batch;

/* Put the next ray of the batch that the fast lanes can take into lane l;
 * a ray whose span would need a clamp is sampled alone right away. */
static void lane_fill(batch *b, lane_state *ls, int l) {
  while (b->next < b->n) {
    int64_t i = b->next++;
    rf__ray *r = b->rays[i];
    /* the next rays' hot line, and, shaded, the direction of a ray whose
     * line is in by now (a perspective view's are apart, one per ray) */
    if (i + 8 < b->n) __builtin_prefetch(b->rays[i + 8]);
    if (b->low && i + 4 < b->n) __builtin_prefetch(b->rays[i + 4]->dir);
    int32_t m = r->kend - r->k;
    uint64_t u[3];
    int inside = m > 0;
    for (int a = 0; a < 3 && inside; a++) {
      u[a] = rf__fix_at(r, a, r->k) - b->base[a];
      inside = span_inside(u[a], (uint64_t)r->dir->du[a], m - 1, b->low, b->lim);
    }
    if (!inside) {
      b->samples += rf__sample_cell(b->x, b->cell, r, &b->done[i]);
      continue;
    }
    for (int a = 0; a < 3; a++) {
      ls->u[a][l] = u[a];
      ls->du[a][l] = (uint64_t)r->dir->du[a];
      /* the direction only shading reads (low is 1 when shaded): unshaded,
       * its line is never touched */
      ls->dir[a][l] = b->low && !b->lit ? (float)r->dir->d[a] : 0.0f;
    }
    if (b->low && b->lit) { /* the half vector, as shade_lit takes it */
      float h[3];
      const float *hp = h;
      if (b->x->half) hp = b->x->half + 3 * r->frame;
      else rf__light_half(b->x, r->dir->d, h);
      for (int a = 0; a < 3; a++) ls->dir[a][l] = hp[a];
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

/* Run the active lanes in lockstep until one leaves the cell, or to the end
 * of the chunk in which one terminates; returns the iterations taken by the
 * lanes that did not terminate, sets *term_mask to the lanes that reached
 * the threshold, ls->tn[l] to the samples each of those took (its last is
 * the one that reached it), and *taken to the lane-samples. A lane that
 * terminates mid-chunk keeps the colour it had then (what it composites
 * after is dropped), while the others finish the chunk whose values are
 * already computed, instead of computing them again after a refill. Idle
 * lanes compute on a valid corner and are ignored. shade: with shading. */
RF__LANES_FN inline __attribute__((always_inline)) int32_t
lanes_run_t(const batch *b, lane_state *ls, int *term_mask, uint64_t *taken, const int shade,
            const int dt, const int lit) {
  enum { L = 4, CH = 16 };
  const rf__ctx *x = b->x;
  const void *cv = b->cell->data;
  const ptrdiff_t RS = (ptrdiff_t)b->cell->row_stride, PS = (ptrdiff_t)b->cell->plane_stride;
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
  /* the four corner pairs' offsets in the cell, and in the packed gradient field */
  const ptrdiff_t off[4] = {0, RS, PS, PS + RS}, goff[4] = {0, D, DD, DD + D};
  /* the corner's offset i + RS j + PS k from the lanes' positions in
   * general registers (integer work beside the vector lanes'), and shaded
   * the packed gradient field's i + D j + D^2 k (the cell's own offset when
   * its layout is packed) */
  const int gsame = RS == D && PS == DD, gmadd = DD < 32768;
  /* shaded and unpacked, the gradient offset from the high words of the
   * vector positions in one pmaddwd (D j + D^2 k), so that the general
   * registers' multiplier carries only the cell's offsets */
  const __m128i gmul = _mm_set1_epi32(D | (int)(DD << 16));
  const ptrdiff_t V = DD * D;
  const float *gx = b->grad, *gy = gx + V, *gz = gy + V;
  const __m128 DX = _mm_loadu_ps(ls->dir[0]), DY = _mm_loadu_ps(ls->dir[1]),
               DZ = _mm_loadu_ps(ls->dir[2]), eps = _mm_set1_ps(1e-12f),
               sign = _mm_set1_ps(-0.0f), ka = _mm_set1_ps(x->light_ka),
               kd = _mm_set1_ps(x->light_kd), ks = _mm_set1_ps(x->light_ks);
  const int shine = shade ? (int)x->light_shine : 0;
  /* the directional light: its direction, and the light grid's transmittance
   * (rf__light_at) for the lanes that need it, 1 elsewhere */
  const __m128 LX = _mm_set1_ps(x->light_f[0]), LY = _mm_set1_ps(x->light_f[1]),
               LZ = _mm_set1_ps(x->light_f[2]), oneka = _mm_set1_ps(1.0f - x->light_ka);
  rf__ray *lray[4] = {NULL, NULL, NULL, NULL};
  if (lit && x->lgrid)
    for (int l = 0; l < L; l++)
      if (ls->active & (1 << l)) lray[l] = b->rays[ls->who[l]];
  __m128 AR = _mm_loadu_ps(ls->acc[0]), AG = _mm_loadu_ps(ls->acc[1]), AB = _mm_loadu_ps(ls->acc[2]),
         AA = _mm_loadu_ps(ls->acc[3]);
  int32_t n = 0;
  int term = 0;
  /* Chunks of CH samples: first every sample's value and table position
   * (independent work, pipelined), then the compositing chain. A lane's
   * samples past its termination are computed and dropped. */
  /* chunks grow from 4: a ray that terminates early wastes little */
  for (int ch = 4; n < m && !term; ch = ch < CH ? 2 * ch : CH) {
    const int cnt = m - n < ch ? m - n : ch;
    __m128 frs[CH];
    int32_t tis[CH][L];
    __m128 g0s[CH], g1s[CH], g2s[CH]; /* shading only */
    for (int j = 0; j < cnt; j++) {
      __m128 f[3];
      __m128i Up[3][2]; /* the positions before this step */
      for (int a = 0; a < 3; a++) { /* the fractions, from the low words */
        Up[a][0] = U[a][0];
        Up[a][1] = U[a][1];
        __m128i low = _mm_castps_si128(even4(_mm_castsi128_ps(U[a][0]), _mm_castsi128_ps(U[a][1])));
        f[a] = _mm_mul_ps(_mm_cvtepi32_ps(_mm_srli_epi32(low, 8)), f24);
        U[a][0] = _mm_add_epi64(U[a][0], DU[a][0]);
        U[a][1] = _mm_add_epi64(U[a][1], DU[a][1]);
      }
      ptrdiff_t q[L], go[L] = {0, 0, 0, 0}; /* the corner's offset in the cell, in the gradient field */
      for (int l = 0; l < L; l++) {
        const ptrdiff_t i0 = (ptrdiff_t)(u[0][l] >> RF__FIX_BITS),
                        j0 = (ptrdiff_t)(u[1][l] >> RF__FIX_BITS),
                        k0 = (ptrdiff_t)(u[2][l] >> RF__FIX_BITS);
        q[l] = i0 + RS * j0 + PS * k0;
        if (shade && !gsame && !gmadd) go[l] = i0 + (ptrdiff_t)D * j0 + DD * k0;
        for (int a = 0; a < 3; a++) u[a][l] += du[a][l];
      }
      if (shade && !gsame && gmadd) {
        __m128i hi[3];
        for (int a = 0; a < 3; a++)
          hi[a] = _mm_castps_si128(odd4(_mm_castsi128_ps(Up[a][0]), _mm_castsi128_ps(Up[a][1])));
        const __m128i yz = _mm_or_si128(hi[1], _mm_slli_epi32(hi[2], 16));
        int32_t ix[L];
        _mm_storeu_si128((__m128i *)(void *)ix, _mm_add_epi32(hi[0], _mm_madd_epi16(yz, gmul)));
        for (int l = 0; l < L; l++) go[l] = ix[l];
      }
      if (shade && gsame)
        for (int l = 0; l < L; l++) go[l] = q[l];
      __m128 v[8];
      for (int c = 0; c < 4; c++) {
        const ptrdiff_t o[4] = {q[0] + off[c], q[1] + off[c], q[2] + off[c], q[3] + off[c]};
        pairs4(cv, dt, o, &v[2 * c], &v[2 * c + 1]);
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
          const ptrdiff_t o0 = go[0], o1 = go[1], o2 = go[2], o3 = go[3];
          const float *pa = gp[a];
          __m128 w[8];
          for (int c = 0; c < 4; c++) {
            __m128 a01 = pair2(pa + o0 + goff[c], pa + o1 + goff[c]),
                   a23 = pair2(pa + o2 + goff[c], pa + o3 + goff[c]);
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
      __m128 T = one; /* the light's transmittance, where a lane needs it */
      if (lit && x->lgrid) {
        __m128 want = _mm_cmpgt_ps(ca, zero);
        if (shade) {
          const __m128 n0 = g0s[j], n1 = g1s[j], n2 = g2s[j];
          __m128 nn = _mm_add_ps(_mm_add_ps(_mm_mul_ps(n0, n0), _mm_mul_ps(n1, n1)), _mm_mul_ps(n2, n2));
          want = _mm_and_ps(want, _mm_cmpgt_ps(nn, eps));
        }
        int need = _mm_movemask_ps(want) & ls->active & ~term;
        if (need) {
          float t4[4] = {1.0f, 1.0f, 1.0f, 1.0f};
          for (int l = 0; l < L; l++)
            if (need & (1 << l)) t4[l] = rf__light_at(x, lray[l], lray[l]->k + ls->taken[l] + n + j);
          T = _mm_loadu_ps(t4);
        }
      }
      if (lit && !shade) { /* emission times ka + (1 - ka) T (light_sample) */
        __m128 mm = _mm_add_ps(ka, _mm_mul_ps(oneka, T));
        cr = _mm_mul_ps(cr, mm);
        cg = _mm_mul_ps(cg, mm);
        cb = _mm_mul_ps(cb, mm);
      }
      if (shade) { /* shade() or shade_lit(), lane-wise; only where it runs: opaque, not flat */
        const __m128 n0 = g0s[j], n1 = g1s[j], n2 = g2s[j];
        __m128 nn = _mm_add_ps(_mm_add_ps(_mm_mul_ps(n0, n0), _mm_mul_ps(n1, n1)), _mm_mul_ps(n2, n2));
        __m128 ok = _mm_and_ps(_mm_cmpgt_ps(nn, eps), _mm_cmpgt_ps(ca, zero));
        __m128 invn = _mm_div_ps(one, _mm_sqrt_ps(nn));
        __m128 ndl, ndh;
        if (!lit) { /* headlight: light and half vector both -d */
          __m128 dot = _mm_add_ps(_mm_add_ps(_mm_mul_ps(n0, DX), _mm_mul_ps(n1, DY)), _mm_mul_ps(n2, DZ));
          ndl = _mm_mul_ps(_mm_xor_ps(dot, sign), invn);
        } else { /* n.l and n.h, h per lane (in dir) */
          __m128 dl = _mm_add_ps(_mm_add_ps(_mm_mul_ps(n0, LX), _mm_mul_ps(n1, LY)), _mm_mul_ps(n2, LZ));
          __m128 dh = _mm_add_ps(_mm_add_ps(_mm_mul_ps(n0, DX), _mm_mul_ps(n1, DY)), _mm_mul_ps(n2, DZ));
          ndl = _mm_mul_ps(dl, invn);
          ndh = _mm_mul_ps(dh, invn);
          __m128 negh = _mm_cmplt_ps(ndh, zero);
          ndh = _mm_or_ps(_mm_and_ps(negh, _mm_xor_ps(ndh, sign)), _mm_andnot_ps(negh, ndh));
        }
        __m128 neg = _mm_cmplt_ps(ndl, zero);
        ndl = _mm_or_ps(_mm_and_ps(neg, _mm_xor_ps(ndl, sign)), _mm_andnot_ps(neg, ndl));
        if (!lit) ndh = ndl;
        __m128 pw = one, pp = ndh; /* pow_shine's squarings */
        for (int e = shine; e; e >>= 1) {
          if (e & 1) pw = _mm_mul_ps(pw, pp);
          pp = _mm_mul_ps(pp, pp);
        }
        __m128 spec, kk;
        if (!lit) {
          spec = _mm_mul_ps(pw, ks);
          kk = _mm_add_ps(ka, _mm_mul_ps(kd, ndl));
        } else { /* pow * ks * T and ka + kd * ndl * T, in shade_lit's order */
          spec = _mm_mul_ps(_mm_mul_ps(pw, ks), T);
          kk = _mm_add_ps(ka, _mm_mul_ps(_mm_mul_ps(kd, ndl), T));
        }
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
      const int now = _mm_movemask_ps(_mm_cmpge_ps(AA, thr)) & ls->active & ~term;
      if (now) { /* their colour now, kept in ls->acc (the others' is in registers) */
        const __m128 acc[4] = {AR, AG, AB, AA};
        for (int c = 0; c < 4; c++)
          _mm_storeu_ps(ls->acc[c], pick4(now, acc[c], _mm_loadu_ps(ls->acc[c])));
        for (int l = 0; l < L; l++)
          if (now & (1 << l)) ls->tn[l] = n + j;
        term |= now;
        if (term == ls->active) break; /* nobody left to finish the chunk */
      }
    }
    n += j; /* with a termination, j is cnt unless every lane terminated */
  }
  memcpy(ls->u, u, sizeof u);
  if (term) { /* a terminated lane keeps what it had at its termination */
    AR = pick4(term, _mm_loadu_ps(ls->acc[0]), AR);
    AG = pick4(term, _mm_loadu_ps(ls->acc[1]), AG);
    AB = pick4(term, _mm_loadu_ps(ls->acc[2]), AB);
    AA = pick4(term, _mm_loadu_ps(ls->acc[3]), AA);
  }
  _mm_storeu_ps(ls->acc[0], AR);
  _mm_storeu_ps(ls->acc[1], AG);
  _mm_storeu_ps(ls->acc[2], AB);
  _mm_storeu_ps(ls->acc[3], AA);
  *term_mask = term;
  uint64_t lane_samples = (uint64_t)n * (uint64_t)__builtin_popcount((unsigned)(ls->active & ~term));
  for (int l = 0; l < L; l++)
    if (term & (1 << l)) lane_samples += (uint64_t)ls->tn[l];
  *taken = lane_samples;
  return n;
}

/* One lane loop per (lighting, type): plain, headlight, directional light
 * shaded, directional light unshaded (emission times the shadow). */
#define RF__LANES_RUN(NAME, SHADE, LIT)                                                   \
  RF__LANES_FN int32_t NAME##_u8(const batch *b, lane_state *ls, int *t, uint64_t *n) {  \
    return lanes_run_t(b, ls, t, n, SHADE, RF_DTYPE_UINT8, LIT);                          \
  }                                                                                       \
  RF__LANES_FN int32_t NAME##_u16(const batch *b, lane_state *ls, int *t, uint64_t *n) { \
    return lanes_run_t(b, ls, t, n, SHADE, RF_DTYPE_UINT16, LIT);                         \
  }                                                                                       \
  RF__LANES_FN int32_t NAME##_i16(const batch *b, lane_state *ls, int *t, uint64_t *n) { \
    return lanes_run_t(b, ls, t, n, SHADE, RF_DTYPE_INT16, LIT);                          \
  }                                                                                       \
  RF__LANES_FN int32_t NAME##_f32(const batch *b, lane_state *ls, int *t, uint64_t *n) { \
    return lanes_run_t(b, ls, t, n, SHADE, RF_DTYPE_FLOAT32, LIT);                        \
  }
RF__LANES_RUN(lanes_run, 0, 0)
RF__LANES_RUN(lanes_run_shade, 1, 0)
RF__LANES_RUN(lanes_run_lit, 1, 1)
RF__LANES_RUN(lanes_run_lit_flat, 0, 1)
#undef RF__LANES_RUN

typedef int32_t lanes_run_fn(const batch *, lane_state *, int *, uint64_t *);
#define RF__BY_DT(NAME, T)                          \
  switch (T) {                                      \
  case RF_DTYPE_UINT8: return NAME##_u8;            \
  case RF_DTYPE_UINT16: return NAME##_u16;          \
  case RF_DTYPE_INT16: return NAME##_i16;           \
  default: return NAME##_f32;                       \
  }
static lanes_run_fn *lanes_runner(rf_dtype t, int shade, int lit) {
  if (lit && shade) RF__BY_DT(lanes_run_lit, t)
  if (lit) RF__BY_DT(lanes_run_lit_flat, t)
  if (shade) RF__BY_DT(lanes_run_shade, t)
  RF__BY_DT(lanes_run, t)
}
#undef RF__BY_DT

/* Every ray of the batch through the fast lanes: a lane that leaves the
 * cell or terminates hands its ray back and takes the next one, so the
 * lanes stay full for the whole cell. */
static uint64_t lanes_rays(const rf__ctx *x, const rf_cell_ref *cell, rf__ray *const *rays, int64_t n,
                           int *done, const int shade, const int lit) {
  enum { L = 4 };
  batch b = {x, cell, rays, n, 0, done, {0, 0, 0}, shade, x->g.cell_dim - 2 - shade, 0, NULL, lit};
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
  lanes_run_fn *run = lanes_runner(cell->dtype, shade, lit);
  lane_state ls;
  ls.active = 0;
  for (int l = 0; l < L; l++) lane_fill(&b, &ls, l);
  const float thr = x->s->opacity_threshold;
  while (ls.active) {
    int term = 0, act = ls.active;
    uint64_t taken = 0;
    const int32_t t = run(&b, &ls, &term, &taken);
    b.samples += taken;
    for (int l = 0; l < L; l++) {
      if (!(act & (1 << l))) continue;
      const int32_t tl = term & (1 << l) ? ls.tn[l] : t;
      ls.rem[l] -= tl;
      ls.taken[l] += tl;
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

/* ---- the light sweep's lanes ----
 * Four light rays of a cell in lockstep, rf__light_span's operations lane
 * by lane: the corner gather and trilinear value as above, the table's
 * alpha (rf__tf_alpha), T *= 1 - alpha, stopping a lane at RF__LIGHT_ZERO.
 * A ray whose span would need rf__light_span's clamp goes through it. */
typedef struct light_lanes {
  uint64_t u[3][4], du[3][4];
  float T[4];
  int32_t rem[4], taken[4];
  int64_t who[4];
  int active;
} light_lanes;

static void light_fill(batch *b, light_lanes *ls, int l) {
  while (b->next < b->n) {
    int64_t i = b->next++;
    rf__ray *r = b->rays[i];
    if (i + 8 < b->n) __builtin_prefetch(b->rays[i + 8]);
    int32_t m = r->kend - r->k;
    uint64_t u[3];
    int inside = m > 0;
    for (int a = 0; a < 3 && inside; a++) {
      u[a] = rf__fix_at(r, a, r->k) - b->base[a];
      inside = span_inside(u[a], (uint64_t)r->dir->du[a], m - 1, 0, b->lim);
    }
    if (!inside) {
      b->samples += rf__light_span(b->x, b->cell, r, &b->done[i]);
      continue;
    }
    for (int a = 0; a < 3; a++) {
      ls->u[a][l] = u[a];
      ls->du[a][l] = (uint64_t)r->dir->du[a];
    }
    ls->T[l] = r->rgba[0];
    ls->rem[l] = m;
    ls->taken[l] = 0;
    ls->who[l] = i;
    ls->active |= 1 << l;
    return;
  }
  for (int a = 0; a < 3; a++) { /* idle: corner (0, 0, 0), masked out */
    ls->u[a][l] = 0;
    ls->du[a][l] = 0;
  }
  ls->T[l] = 1.0f;
  ls->rem[l] = INT32_MAX;
  ls->active &= ~(1 << l);
}

RF__LANES_FN inline __attribute__((always_inline)) int32_t
light_run_t(const batch *b, light_lanes *ls, int *term_mask, const int dt) {
  enum { L = 4 };
  const rf__ctx *x = b->x;
  const void *cv = b->cell->data;
  const ptrdiff_t RS = (ptrdiff_t)b->cell->row_stride, PS = (ptrdiff_t)b->cell->plane_stride;
  const ptrdiff_t off[4] = {0, RS, PS, PS + RS};
  int32_t m = INT32_MAX;
  for (int l = 0; l < L; l++)
    if (ls->rem[l] < m) m = ls->rem[l];
  uint64_t u[3][L], du[3][L];
  memcpy(u, ls->u, sizeof u);
  memcpy(du, ls->du, sizeof du);
  const __m128 f24 = _mm_set1_ps(0x1p-24f), lo = _mm_set1_ps(x->tf_lo),
               inv = _mm_set1_ps(x->tf_inv), zero = _mm_setzero_ps(), one = _mm_set1_ps(1.0f),
               top = _mm_set1_ps((float)(RF_TF_TABLE - 1)), tzero = _mm_set1_ps(RF__LIGHT_ZERO);
  const __m128i imax = _mm_set1_epi32(RF_TF_TABLE - 2);
  const float *tab = x->tf_tab;
  __m128 T = _mm_loadu_ps(ls->T);
  int32_t n = 0;
  int term = 0;
  while (n < m && !term) {
    ptrdiff_t q[L];
    float fl[3][L];
    for (int l = 0; l < L; l++) {
      q[l] = (ptrdiff_t)(u[0][l] >> RF__FIX_BITS) + RS * (ptrdiff_t)(u[1][l] >> RF__FIX_BITS) +
             PS * (ptrdiff_t)(u[2][l] >> RF__FIX_BITS);
      for (int a = 0; a < 3; a++) {
        fl[a][l] = (float)(int32_t)((uint32_t)u[a][l] >> 8);
        u[a][l] += du[a][l];
      }
    }
    __m128 f[3];
    for (int a = 0; a < 3; a++) f[a] = _mm_mul_ps(_mm_loadu_ps(fl[a]), f24);
    __m128 v[8];
    for (int c = 0; c < 4; c++) {
      const ptrdiff_t o[4] = {q[0] + off[c], q[1] + off[c], q[2] + off[c], q[3] + off[c]};
      pairs4(cv, dt, o, &v[2 * c], &v[2 * c + 1]);
    }
    __m128 x00 = lerp4(v[0], v[1], f[0]), x10 = lerp4(v[2], v[3], f[0]);
    __m128 x01 = lerp4(v[4], v[5], f[0]), x11 = lerp4(v[6], v[7], f[0]);
    __m128 y0 = lerp4(x00, x10, f[1]), y1 = lerp4(x01, x11, f[1]);
    __m128 val = lerp4(y0, y1, f[2]);
    /* rf__tf_alpha, lane-wise (maxps maps NaN to 0) */
    __m128 sv = _mm_min_ps(_mm_max_ps(_mm_mul_ps(_mm_sub_ps(val, lo), inv), zero), one);
    __m128 xf = _mm_mul_ps(sv, top);
    __m128i iv = _mm_cvttps_epi32(xf);
    iv = _mm_add_epi32(iv, _mm_cmpgt_epi32(iv, imax));
    __m128 fr = _mm_sub_ps(xf, _mm_cvtepi32_ps(iv));
    int32_t ti[L];
    _mm_storeu_si128((__m128i *)(void *)ti, _mm_slli_epi32(iv, 2));
    __m128 ta = _mm_set_ps(tab[ti[3] + 3], tab[ti[2] + 3], tab[ti[1] + 3], tab[ti[0] + 3]);
    __m128 tb = _mm_set_ps(tab[ti[3] + 7], tab[ti[2] + 7], tab[ti[1] + 7], tab[ti[0] + 7]);
    __m128 alpha = lerp4(ta, tb, fr);
    T = _mm_mul_ps(T, _mm_sub_ps(one, alpha));
    n++;
    term = _mm_movemask_ps(_mm_cmplt_ps(T, tzero)) & ls->active;
  }
  memcpy(ls->u, u, sizeof u);
  _mm_storeu_ps(ls->T, T);
  *term_mask = term;
  return n;
}

#define RF__LIGHT_RUN(NAME, DT)                                                 \
  RF__LANES_FN int32_t NAME(const batch *b, light_lanes *ls, int *term) {      \
    return light_run_t(b, ls, term, DT);                                        \
  }
RF__LIGHT_RUN(light_run_u8, RF_DTYPE_UINT8)
RF__LIGHT_RUN(light_run_u16, RF_DTYPE_UINT16)
RF__LIGHT_RUN(light_run_i16, RF_DTYPE_INT16)
RF__LIGHT_RUN(light_run_f32, RF_DTYPE_FLOAT32)
#undef RF__LIGHT_RUN

/* rf__light_rays_fn: the light batch through the lanes, a lane refilled
 * from the batch when its ray leaves the cell or its light is spent. */
static uint64_t lanes_light_rays(const rf__ctx *x, const rf_cell_ref *cell, rf__ray *const *rays,
                                 int64_t n, int *done) {
  enum { L = 4 };
  batch b = {x, cell, rays, n, 0, done, {0, 0, 0}, 0, x->g.cell_dim - 2, 0, NULL, 0};
  for (int a = 0; a < 3; a++)
    b.base[a] = (uint64_t)((int64_t)rays[0]->c[a] * x->g.cell - x->g.ghost + RF__FIX_BIAS)
                << RF__FIX_BITS;
  int32_t (*run)(const batch *, light_lanes *, int *) =
      cell->dtype == RF_DTYPE_UINT8    ? light_run_u8
      : cell->dtype == RF_DTYPE_UINT16 ? light_run_u16
      : cell->dtype == RF_DTYPE_INT16  ? light_run_i16
                                       : light_run_f32;
  light_lanes ls;
  ls.active = 0;
  for (int l = 0; l < L; l++) light_fill(&b, &ls, l);
  while (ls.active) {
    int term = 0, act = ls.active;
    int32_t t = run(&b, &ls, &term);
    b.samples += (uint64_t)t * (uint64_t)__builtin_popcount((unsigned)act);
    for (int l = 0; l < L; l++) {
      if (!(act & (1 << l))) continue;
      ls.rem[l] -= t;
      ls.taken[l] += t;
      if (ls.rem[l] > 0 && !(term & (1 << l))) continue;
      rf__ray *r = rays[ls.who[l]];
      r->rgba[0] = ls.T[l];
      r->k += ls.taken[l];
      done[ls.who[l]] = ls.T[l] < RF__LIGHT_ZERO;
      light_fill(&b, &ls, l);
    }
  }
  return b.samples;
}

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

/* rf__sample_rays: unshaded through the lanes; shaded through them when
 * shade_fast says so, else through the portable kernel. */
static uint64_t lanes_sample_rays(const rf__ctx *x, const rf_cell_ref *cell, rf__ray *const *rays,
                                  int64_t n, int *done) {
  /* the directional light: shaded by shade_lit, unshaded the emission times
   * the shadow (nothing without shadows: light_sample) */
  const int lit = x->lit && (x->s->shading || x->lgrid);
  if (!x->s->shading) return lanes_rays(x, cell, rays, n, done, 0, lit);
  if (shade_fast(x, rays, n)) return lanes_rays(x, cell, rays, n, done, 1, lit);
  return rf__rays_lanes(x, cell, rays, n, done);
}

#endif
