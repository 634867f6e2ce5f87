/* Views and the cell walk: a frame's camera to rays (parallel or
 * perspective), box clipping, and the 3D DDA that moves a ray from cell to
 * cell. Every traversal walks rays with these functions, so every traversal
 * sees the same cell boundaries and the same sample ranges. */
#include <float.h>
#include <math.h>

#include "engine.h"

#if defined(__SSE2__)
#include <emmintrin.h>
#endif

#define RF__DEG (3.14159265358979323846 / 180.0)

void rf_camera_default(rf_camera *c) {
  c->projection = RF_PROJECTION_PARALLEL;
  c->azimuth = 30.0;
  c->elevation = 20.0;
  c->zoom = 1.0;
  c->fov = 30.0;
}

rf_status rf_camera_check(const rf_camera *c) {
  if (!c) return RF_EINVAL;
  if (c->projection != RF_PROJECTION_PARALLEL && c->projection != RF_PROJECTION_PERSPECTIVE)
    return RF_EINVAL;
  if (!isfinite(c->azimuth) || !isfinite(c->elevation) || !isfinite(c->zoom) ||
      !isfinite(c->fov))
    return RF_ERANGE;
  if (c->zoom <= 0 || fabs(c->elevation) >= 90.0 || c->fov < RF_FOV_MIN || c->fov >= RF_FOV_MAX)
    return RF_ERANGE;
  return RF_OK;
}

void rf__frame_camera(const rf_render_settings *s, int frame, rf_camera *out) {
  *out = s->camera;
  out->azimuth = s->camera.azimuth + (double)frame * s->rotate;
}

static void cross(const double a[3], const double b[3], double o[3]) {
  o[0] = a[1] * b[2] - a[2] * b[1];
  o[1] = a[2] * b[0] - a[0] * b[2];
  o[2] = a[0] * b[1] - a[1] * b[0];
}

void rf__view_setup(rf__view *v, const rf_camera *cam, const rf_grid *g, int width, int height) {
  double az = cam->azimuth * RF__DEG, el = cam->elevation * RF__DEG, diag2 = 0;
  double p[3] = {cos(el) * sin(az), -cos(el) * cos(az), sin(el)};
  double up[3] = {-sin(el) * sin(az), sin(el) * cos(az), cos(el)};
  memset(v, 0, sizeof *v);
  v->perspective = cam->projection == RF_PROJECTION_PERSPECTIVE;
  v->width = width;
  v->height = height;
  for (int a = 0; a < 3; a++) {
    double L = (double)g->dims[a] * g->spacing[a];
    v->centre[a] = 0.5 * L;
    diag2 += L * L;
    v->dir[a] = -p[a];
    v->up[a] = up[a];
  }
  double diag = sqrt(diag2);
  cross(v->dir, v->up, v->right);
  if (v->perspective) {
    double dist = 0.5 * diag / sin(0.5 * cam->fov * RF__DEG);
    for (int a = 0; a < 3; a++) v->eye[a] = v->centre[a] + p[a] * dist;
    v->tan_half = tan(0.5 * cam->fov * RF__DEG) / cam->zoom;
  } else {
    int side = width > height ? width : height;
    v->pix = diag / cam->zoom / (double)side;
    v->back = diag;
    for (int a = 0; a < 3; a++) v->eye[a] = v->centre[a];
  }
}

/* The perspective key is sum_a |c_a - e_a| over the eye's cell e. Where the
 * eye lies outside the grid on an axis (e_a < 0, or e_a >= n_a), every cell
 * has c_a > e_a (or < e_a), so that axis's term is c_a - e_a (or e_a - c_a):
 * moving the eye along the axis, still outside, shifts every key by the same
 * constant, and the FTBL (keys ascending, ties by cell id) is unchanged. So
 * e_a is clamped to -1 or n_a, and two frames whose clamped eye cells agree
 * have one order and share a sweep. The order is still front to back for
 * the real eye: a ray from an eye outside on axis a reaches the grid only
 * moving towards it (d_a > 0 for e_a < 0), so along the ray c_a - (-1)
 * grows exactly as c_a - e_a does; on an axis where the eye is inside, each
 * step of a ray moves c_a away from e_a. Every step of a ray's cell walk
 * changes one c_a by one, so its key rises by exactly 1 per cell: strictly
 * increasing along every ray of every frame of the phase (test_engine). */
void rf__view_keyfn(const rf__view *v, const rf_grid *g, rf__keyfn *kf) {
  memset(kf, 0, sizeof *kf);
  kf->perspective = v->perspective;
  for (int a = 0; a < 3; a++) {
    if (v->perspective) {
      double cw = (double)g->cell * g->spacing[a];
      double e = floor(v->eye[a] / cw);
      kf->eye_cell[a] = e < 0 ? -1 : e >= g->ncells[a] ? g->ncells[a] : (int64_t)e;
    } else {
      kf->sign[a] = v->dir[a] < 0 ? -1 : 1;
    }
  }
}

void rf__frame_keyfn(const rf_render_settings *s, const rf_grid *g, int frame, rf__keyfn *kf) {
  rf_camera cam;
  rf__view v;
  rf__frame_camera(s, frame, &cam);
  rf__view_setup(&v, &cam, g, s->width, s->height);
  rf__view_keyfn(&v, g, kf);
}

int rf__keyfn_equal(const rf__keyfn *a, const rf__keyfn *b) {
  if (a->perspective != b->perspective) return 0;
  for (int i = 0; i < 3; i++)
    if (a->sign[i] != b->sign[i] || a->eye_cell[i] != b->eye_cell[i]) return 0;
  return 1;
}

/* Slab clip against [0, box]; returns 0 on a miss. */
static int clip_box(const rf__ctx *x, const double o[3], const rf__raydir *rd, double *t0,
                    double *t1) {
  double lo = 0.0, hi = DBL_MAX;
  for (int a = 0; a < 3; a++) {
    if (rd->d[a] == 0.0) {
      if (o[a] < 0.0 || o[a] > x->box[a]) return 0;
      continue;
    }
    double inv = rd->inv_d[a];
    double ta = (0.0 - o[a]) * inv, tb = (x->box[a] - o[a]) * inv;
    if (ta > tb) {
      double t = ta;
      ta = tb;
      tb = t;
    }
    if (ta > lo) lo = ta;
    if (tb < hi) hi = tb;
  }
  *t0 = lo;
  *t1 = hi;
  return lo < hi;
}


/* Which cell owns a sample on a face: the one the walk is in at the
 * sample's t, and the walk decides by the faces' t alone, each computed as
 * ((c + (s > 0)) E h - o) / d from the cell index (rf__face_t). The entry
 * cell found from the entry point's position can disagree with those t by a
 * rounding when the ray runs along a face (d[a] ~ 1e-16 from sin 180 deg,
 * the origin on the face): then the face it "leaves" by is at t < t0, the
 * first span ends before it starts, and the next cell's samples would begin
 * before t0 -- samples taken twice, and an image that depends on the cell
 * size. So here the entry cell is moved, axis by axis, until its own faces
 * bracket t0 as the walk computes them: entered at or before t0, left after
 * it. Every later cell then follows from the same face t, which increase
 * along each axis, so the spans [k, kend) tile [kb(t0), kb(t1)) exactly once,
 * whatever the cell size (docs/design.md, Invariants). A face depends on
 * its own axis alone, so each axis is one scalar walk: from the guess c on
 * moving axis a, whose exit face t is *tn, to the cell returned, *tn its
 * exit face. */
static int32_t entry_by_faces(const rf__ctx *x, const double o[3], const rf__raydir *rd, int a,
                              double t0, int32_t c, double *tn) {
  const int s = rd->step[a], n = x->g.ncells[a];
  const double oa = o[a], inv = rd->inv_d[a];
  while (*tn <= t0 && (uint32_t)(c + s) < (uint32_t)n) {
    c += s; /* left this cell along a before t0 */
    *tn = rf__face_t_axis(x, oa, inv, s, c, a);
  }
  for (;;) {
    const int32_t b = c - s;
    if ((uint32_t)b >= (uint32_t)n || !(rf__face_t_axis(x, oa, inv, s, b, a) > t0)) break;
    c = b; /* not yet entered along a at t0 */
    *tn = rf__face_t_axis(x, oa, inv, s, c, a);
  }
  return c;
}

static void set_span(const rf__ctx *x, rf__ray *r) {
  double t = r->texit;
  for (int a = 0; a < 3; a++)
    if (r->tnext[a] < t) t = r->tnext[a];
  r->kend = rf__kb(x, t);
}

/* The fixed-point position of the first sample and the step per sample,
 * rounded once from the double ray; everything after is exact integer
 * arithmetic, the same in every traversal and in the reference. */
static void fix_setup(const rf__ctx *x, rf__ray *r) {
  const double one = 4294967296.0; /* 2^RF__FIX_BITS */
  const double t = (double)r->k0 * x->dt;
  for (int a = 0; a < 3; a++) {
    double u = (r->o[a] + t * r->dir->d[a]) * x->inv_sp[a] - 0.5 + RF__FIX_BIAS;
    u = u > 0.0 ? u : 0.0; /* only a sample-less ray can fall below */
    u = u < 0x1p30 ? u : 0x1p30;
    r->u0[a] = (uint64_t)(int64_t)(u * one); /* in [0, 2^62]: one signed conversion, exact */
  }
}

void rf__ray_dir(const rf__ctx *x, const double d[3], rf__raydir *rd) {
  const double one = 4294967296.0; /* 2^RF__FIX_BITS */
  for (int a = 0; a < 3; a++) {
    rd->d[a] = d[a];
    rd->inv_d[a] = d[a] != 0.0 ? 1.0 / d[a] : 0.0;
    rd->step[a] = (int8_t)(d[a] > 0 ? 1 : d[a] < 0 ? -1 : 0);
    rd->du[a] = (int64_t)llrint(x->dt * d[a] * x->inv_sp[a] * one);
    rd->inv_du[a] = rd->du[a] != 0 ? 1.0 / fabs((double)rd->du[a]) : 0.0;
  }
}

/* floor(q) as an integer, without a call: exact for |q| < 2^63. */
static inline int64_t ifloor(double q) {
  int64_t i = (int64_t)q;
  return i - ((double)i > q);
}

/* What a start leaves in a ray that misses the box (only these fields). */
static void start_missed(rf__ray *r, const rf__raydir *rd) {
  r->dir = rd;
  for (int c = 0; c < 4; c++) r->rgba[c] = 0.0f;
  r->k0 = r->k = r->kend = 0;
  r->pixel = r->frame = 0;
}

int rf__ray_start_dir(const rf__ctx *x, rf__ray *r, const double o[3], const rf__raydir *rd) {
  double t0, t1;
  r->dir = rd;
  if (!clip_box(x, o, rd, &t0, &t1)) { /* what a missed ray is used for: its (clear) pixel */
    start_missed(r, rd);
    return 0;
  }
  for (int a = 0; a < 3; a++) {
    r->o[a] = o[a];
    double p = o[a] + t0 * rd->d[a];
    /* Along a moving axis the cell is only a first guess, which
     * entry_by_faces moves to the one whose faces bracket t0, from
     * wherever it starts: a product will do. A constant coordinate keeps
     * its cell as found here, so it is exact. */
    const int s = rd->step[a];
    int64_t g = s ? ifloor(p * x->inv_cw[a]) : ifloor(p / x->cw[a]);
    if (g < 0) g = 0;
    if (g >= x->g.ncells[a]) g = x->g.ncells[a] - 1;
    int32_t c = (int32_t)g;
    double tn = DBL_MAX; /* a constant coordinate: its cell is exact, and never left */
    if (s) {
      tn = rf__face_t_axis(x, o[a], rd->inv_d[a], s, c, a);
      c = entry_by_faces(x, o, rd, a, t0, c, &tn);
    }
    r->c[a] = c; /* each axis in registers, stored once */
    r->tnext[a] = tn;
    r->rgba[a] = 0.0f;
  }
  r->rgba[3] = 0.0f;
  r->pixel = r->frame = 0;
  r->texit = t1;
  r->k = r->k0 = rf__kb(x, t0);
  fix_setup(x, r);
  set_span(x, r);
  /* kend is kb of a t <= t1, so a first span with samples answers alone */
  return r->kend > r->k || rf__kb(x, t1) > r->k;
}

#if defined(__SSE2__)
/* Two rays in the two lanes of SSE2 doubles: every operation of
 * rf__ray_start_dir, lane by lane and in its order (no FMA: the build keeps
 * products and sums apart), so the same bits. min and max stand for its
 * compare-and-pick steps with the operands in the order that gives the same
 * pick, NaN included: _mm_min_pd(a, b) is a < b ? a : b, _mm_max_pd(a, b)
 * is a > b ? a : b. The integer steps (floor, the clamp, ceil) run on
 * int32 lanes, so the pair takes them only where every value involved is
 * below 2^30 in magnitude; and it takes no walk: where entry_by_faces would
 * move a lane's guess, or a direction differs in its zero or sign pattern,
 * both rays start one by one instead. Nothing is stored before that is
 * decided. */
static inline __m128d pair_pd(double a, double b) { return _mm_set_pd(b, a); }
static inline double hi_pd(__m128d v) { return _mm_cvtsd_f64(_mm_unpackhi_pd(v, v)); }
/* floor of q (|q| < 2^30) as int32 lanes 0 and 1: trunc, less one where
 * that is above q (ifloor) */
static inline __m128i floor_epi32(__m128d q) {
  const __m128i i = _mm_cvttpd_epi32(q);
  const __m128i above = _mm_shuffle_epi32(_mm_castpd_si128(_mm_cmpgt_pd(_mm_cvtepi32_pd(i), q)),
                                          _MM_SHUFFLE(3, 3, 2, 0));
  return _mm_add_epi32(i, above);
}
/* (int32_t)ceil(q) (|q| < 2^30): trunc, plus one where that is below q */
static inline __m128i ceil_epi32(__m128d q) {
  const __m128i i = _mm_cvttpd_epi32(q);
  const __m128i below = _mm_shuffle_epi32(_mm_castpd_si128(_mm_cmplt_pd(_mm_cvtepi32_pd(i), q)),
                                          _MM_SHUFFLE(3, 3, 2, 0));
  return _mm_sub_epi32(i, below);
}
/* lanes 0 and 1 of q all below 2^30 in magnitude (not NaN) */
static inline int small_pd(__m128d q) {
  const __m128d mag = _mm_andnot_pd(_mm_set1_pd(-0.0), q);
  return _mm_movemask_pd(_mm_cmplt_pd(mag, _mm_set1_pd(0x1p30))) == 3;
}
/* bits 0 and 1: int32 lanes 0 and 1 of mask m set */
static inline int lanes_epi32(__m128i m) {
  return _mm_movemask_pd(_mm_castsi128_pd(_mm_shuffle_epi32(m, _MM_SHUFFLE(1, 1, 0, 0))));
}
static inline int32_t lane_epi32(__m128i v, int l) {
  return _mm_cvtsi128_si32(l ? _mm_shuffle_epi32(v, _MM_SHUFFLE(1, 1, 1, 1)) : v);
}

int rf__ray_start_dir2(const rf__ctx *x, rf__ray *r0, rf__ray *r1, const double o0[3],
                       const double o1[3], const rf__raydir *rd0, const rf__raydir *rd1) {
  for (int a = 0; a < 3; a++)
    if (rd0->step[a] != rd1->step[a] || (rd0->d[a] == 0.0) != (rd0->step[a] == 0) ||
        (rd1->d[a] == 0.0) != (rd1->step[a] == 0))
      goto alone;
  {
    const __m128d zero = _mm_setzero_pd();
    __m128d O[3], D[3], INV[3];
    __m128d lo = zero, hi = _mm_set1_pd(DBL_MAX);
    int out = 0; /* lanes outside the slab of an axis they run along */
    for (int a = 0; a < 3; a++) { /* clip_box */
      O[a] = pair_pd(o0[a], o1[a]);
      D[a] = pair_pd(rd0->d[a], rd1->d[a]);
      INV[a] = pair_pd(rd0->inv_d[a], rd1->inv_d[a]);
      const __m128d box = _mm_set1_pd(x->box[a]);
      if (rd0->step[a] == 0) {
        out |= _mm_movemask_pd(_mm_or_pd(_mm_cmplt_pd(O[a], zero), _mm_cmpgt_pd(O[a], box)));
        continue;
      }
      const __m128d ta = _mm_mul_pd(_mm_sub_pd(zero, O[a]), INV[a]),
                    tb = _mm_mul_pd(_mm_sub_pd(box, O[a]), INV[a]);
      lo = _mm_max_pd(_mm_min_pd(tb, ta), lo); /* the nearer, if above lo */
      hi = _mm_min_pd(_mm_max_pd(ta, tb), hi); /* the farther, if below hi */
    }
    const int hit = _mm_movemask_pd(_mm_cmplt_pd(lo, hi)) & ~out;
    if (!hit) {
      start_missed(r0, rd0);
      start_missed(r1, rd1);
      return 0;
    }
    if (hit != 3) goto alone; /* one lane's values need not be small */
    __m128i C[3];
    __m128d TN[3];
    for (int a = 0; a < 3; a++) {
      const int s = rd0->step[a];
      const __m128d p = _mm_add_pd(O[a], _mm_mul_pd(lo, D[a]));
      const __m128d q = s ? _mm_mul_pd(p, _mm_set1_pd(x->inv_cw[a]))
                          : _mm_div_pd(p, _mm_set1_pd(x->cw[a]));
      if (!small_pd(q)) goto alone;
      __m128i g = floor_epi32(q);
      const __m128i n1 = _mm_set1_epi32(x->g.ncells[a] - 1);
      g = _mm_andnot_si128(_mm_cmplt_epi32(g, _mm_setzero_si128()), g);
      const __m128i big = _mm_cmpgt_epi32(g, n1);
      g = _mm_or_si128(_mm_and_si128(big, n1), _mm_andnot_si128(big, g));
      C[a] = g;
      TN[a] = _mm_set1_pd(DBL_MAX);
      if (!s) continue;
      /* rf__face_t_axis of the guess, and of the cell before it: the guess
       * is the cell entry_by_faces keeps when it was left after t0 (or is
       * the last) and the one before was entered at or before t0 (or there
       * is none) */
      const __m128d cw = _mm_set1_pd(x->cw[a]);
      const __m128i up = _mm_set1_epi32(s > 0), sv = _mm_set1_epi32(s);
      const __m128d tn = _mm_mul_pd(
          _mm_sub_pd(_mm_mul_pd(_mm_cvtepi32_pd(_mm_add_epi32(g, up)), cw), O[a]), INV[a]);
      const __m128i b = _mm_sub_epi32(g, sv);
      const __m128d tb = _mm_mul_pd(
          _mm_sub_pd(_mm_mul_pd(_mm_cvtepi32_pd(_mm_add_epi32(b, up)), cw), O[a]), INV[a]);
      const __m128i nn = _mm_set1_epi32(x->g.ncells[a]);
      /* c + s and c - s inside [0, n): signed compares, as n < 2^31 */
      const __m128i fwd_in = _mm_andnot_si128(_mm_cmplt_epi32(_mm_add_epi32(g, sv), _mm_setzero_si128()),
                                              _mm_cmplt_epi32(_mm_add_epi32(g, sv), nn));
      const __m128i back_in = _mm_andnot_si128(_mm_cmplt_epi32(b, _mm_setzero_si128()),
                                               _mm_cmplt_epi32(b, nn));
      const int fwd = _mm_movemask_pd(_mm_cmple_pd(tn, lo)) & lanes_epi32(fwd_in),
                back = _mm_movemask_pd(_mm_cmpgt_pd(tb, lo)) & lanes_epi32(back_in);
      if ((fwd | back) & 3) goto alone;
      TN[a] = tn;
    }
    /* k = k0 = rf__kb(t0); fix_setup; set_span; and rf__kb(t1) */
    const __m128d dt = _mm_set1_pd(x->dt);
    const __m128d q0 = _mm_div_pd(lo, dt), q1 = _mm_div_pd(hi, dt);
    if (!small_pd(q0) || !small_pd(q1)) goto alone;
    const __m128i K = ceil_epi32(q0), K1 = ceil_epi32(q1);
    const __m128d t = _mm_mul_pd(_mm_cvtepi32_pd(K), dt);
    __m128d te = hi;
    for (int a = 0; a < 3; a++) te = _mm_min_pd(TN[a], te);
    const __m128d qe = _mm_div_pd(te, dt);
    if (!small_pd(qe)) goto alone;
    const __m128i KE = ceil_epi32(qe);
    int64_t u0[2][3];
    for (int a = 0; a < 3; a++) {
      __m128d u = _mm_add_pd(_mm_sub_pd(_mm_mul_pd(_mm_add_pd(O[a], _mm_mul_pd(t, D[a])),
                                                   _mm_set1_pd(x->inv_sp[a])),
                                        _mm_set1_pd(0.5)),
                             _mm_set1_pd((double)RF__FIX_BIAS));
      u = _mm_max_pd(u, zero);
      u = _mm_min_pd(u, _mm_set1_pd(0x1p30));
      u = _mm_mul_pd(u, _mm_set1_pd(4294967296.0));
      u0[0][a] = (int64_t)_mm_cvtsd_f64(u);
      u0[1][a] = (int64_t)hi_pd(u);
    }
    rf__ray *r[2] = {r0, r1};
    const rf__raydir *rd[2] = {rd0, rd1};
    const double *o[2] = {o0, o1};
    int res = 0;
    for (int l = 0; l < 2; l++) {
      rf__ray *q = r[l];
      q->dir = rd[l];
      for (int a = 0; a < 3; a++) {
        q->o[a] = o[l][a];
        q->c[a] = lane_epi32(C[a], l);
        q->tnext[a] = l ? hi_pd(TN[a]) : _mm_cvtsd_f64(TN[a]);
        q->rgba[a] = 0.0f;
        q->u0[a] = (uint64_t)u0[l][a];
      }
      q->rgba[3] = 0.0f;
      q->pixel = q->frame = 0;
      q->texit = l ? hi_pd(hi) : _mm_cvtsd_f64(hi);
      q->k = q->k0 = lane_epi32(K, l);
      q->kend = lane_epi32(KE, l);
      res |= (q->kend > q->k || lane_epi32(K1, l) > q->k) << l;
    }
    return res;
  }
alone:
  return rf__ray_start_dir(x, r0, o0, rd0) | rf__ray_start_dir(x, r1, o1, rd1) << 1;
}
#else
int rf__ray_start_dir2(const rf__ctx *x, rf__ray *r0, rf__ray *r1, const double o0[3],
                       const double o1[3], const rf__raydir *rd0, const rf__raydir *rd1) {
  return rf__ray_start_dir(x, r0, o0, rd0) | rf__ray_start_dir(x, r1, o1, rd1) << 1;
}
#endif

int rf__ray_hits(const rf__ctx *x, const double o[3], const rf__raydir *rd) {
  double t0, t1;
  return clip_box(x, o, rd, &t0, &t1) && rf__kb(x, t1) > rf__kb(x, t0);
}

int rf__ray_start(const rf__ctx *x, rf__ray *r, rf__raydir *rd, const double o[3],
                  const double d[3]) {
  rf__ray_dir(x, d, rd);
  return rf__ray_start_dir(x, r, o, rd);
}

int rf__ray_step(const rf__ctx *x, rf__ray *r) {
  return rf__walk_step(x, r, r->c, r->tnext, &r->k, &r->kend);
}

int rf__ray_seek(const rf__ctx *x, rf__ray *r) {
  return rf__walk_seek(x, r, r->c, r->tnext, &r->k, &r->kend);
}
