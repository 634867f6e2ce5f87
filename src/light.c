/* The directional light and its shadows (docs/design.md, "Light and
 * shadows"): the light's set-up, the light rays and their kernel, and the
 * light sweep.
 *
 * The light grid has a node every lres voxels on each axis, node i of an
 * axis at voxel coordinate i * lres (voxel centres at integers), ln =
 * ceil((N - 1) / lres) + 1 nodes, so the last one is at or beyond the last
 * voxel. A node's transmittance is a pure function of the node: the
 * product, in sample order, of 1 - alpha over the samples k >= 1 of the
 * ray from the node towards the light (t_k = k dt, the eye rays' fixed-point
 * positions, corner gather, trilinear interpolation and transfer-function
 * opacity) inside the volume box; the node's own sample (k = 0) is left out,
 * so a surface does not shadow itself. Cells only say where a ray's samples
 * are read from, so no cell size, worker count or cache changes a bit.
 *
 * The light sweep is a ray-front in the light's order: every light ray is
 * linked to the first cell it samples, the worker walks the FTBL of the
 * light direction (the parallel key function of the direction the light
 * rays travel), one active cell at a time, serves every light ray waiting
 * there and relinks each to its next cell, always later in that FTBL. A
 * non-home cell is loaded only when it becomes active with rays waiting, so
 * each one the sweep needs is loaded once and no other (refetches 0 at any
 * cache size). The light is fixed to the world: one sweep per render serves
 * every frame and every phase. The workers split the segments by slabs of
 * cells and read one combined grid (rf__light_run). */
#include <stdlib.h>
#include <time.h>

#include "engine.h"
#include "rayfront/store.h"
#include "store/store_internal.h"

#define RF__LIGHT_DEG (3.14159265358979323846 / 180.0)

void rf__light_half(const rf__ctx *x, const double d[3], float h[3]) {
  const float *L = x->light_f;
  float v[3] = {L[0] - (float)d[0], L[1] - (float)d[1], L[2] - (float)d[2]};
  float h2 = v[0] * v[0] + v[1] * v[1] + v[2] * v[2];
  float inv = h2 > 1e-12f ? 1.0f / sqrtf(h2) : 0.0f;
  for (int a = 0; a < 3; a++) h[a] = v[a] * inv;
}

rf_status rf__light_setup(rf__ctx *x, const rf_render_settings *s) {
  x->lit = s->light || s->shadows;
  x->lgrid = NULL;
  x->half = NULL;
  double az = s->light_azimuth * RF__LIGHT_DEG, el = s->light_elevation * RF__LIGHT_DEG;
  /* the camera's convention: where an eye at (az, el) would be */
  double p[3] = {cos(el) * sin(az), -cos(el) * cos(az), sin(el)};
  for (int a = 0; a < 3; a++) {
    x->light_dir[a] = p[a];
    x->light_f[a] = (float)p[a];
  }
  x->lres = s->shadow_res > 0 ? s->shadow_res : RF_SHADOW_RES_DEFAULT;
  /* The light grid's own grid: level L's (the light from a coarser level),
   * whose voxels its nodes are counted in. */
  rf_grid lg = x->g;
  x->llevel = 0;
  if (s->shadows && s->shadow_level > 0) {
    x->lres >>= s->shadow_level;
    if (!x->on_light_level) {
      rf_status st = rf__level_grid(&x->g, s->shadow_level, &lg);
      if (st != RF_OK) return st;
      x->llevel = s->shadow_level;
      for (int a = 0; a < 3; a++) x->lscale[a] = (double)lg.dims[a] / (double)x->g.dims[a];
    }
  }
  x->lres_inv = 1.0f / (float)x->lres;
  for (int a = 0; a < 3; a++)
    x->ln[a] = (lg.dims[a] - 1 + x->lres - 1) / x->lres + 1;
  /* The segments run along the axis whose next node plane the light ray
   * reaches first (ties to the lower axis). */
  double best = -1.0;
  for (int a = 0; a < 3; a++) {
    double rate = fabs(p[a]) / ((double)x->lres * lg.spacing[a]);
    if (rate > best) {
      best = rate;
      x->laxis = a;
    }
  }
  x->lstep = p[x->laxis] > 0 ? 1 : -1;
  x->ltq = 1.0 / best;
  for (int a = 0; a < 3; a++) x->lslope[a] = x->ltq * p[a] / lg.spacing[a];
  if (!x->lit || s->camera.projection != RF_PROJECTION_PARALLEL) return RF_OK;
  /* a parallel frame's rays share one direction, so one half vector */
  x->half = rf__malloc((size_t)s->frames * 3 * sizeof *x->half);
  if (!x->half) return RF_ENOMEM;
  for (int f = 0; f < s->frames; f++) {
    rf_camera cam;
    rf__view v;
    rf__frame_camera(s, f, &cam);
    rf__view_setup(&v, &cam, &x->g, s->width, s->height);
    rf__light_half(x, v.dir, x->half + 3 * f);
  }
  return RF_OK;
}

rf_status rf__light_level_ctx(rf__ctx *xl, const rf_grid *g0, const rf_render_settings *s) {
  const int L = s->shadow_level;
  memset(xl, 0, sizeof *xl);
  xl->on_light_level = 1;
  rf_status st = rf__level_grid(g0, L, &xl->g);
  if (st == RF_OK) st = rf__ctx_init(xl, s);
  float *tab = st == RF_OK ? rf__malloc((size_t)RF_TF_TABLE * 4 * sizeof *tab) : NULL;
  if (st == RF_OK && !tab) st = RF_ENOMEM;
  if (st != RF_OK) {
    rf__light_level_ctx_free(xl);
    return st;
  }
  /* Its own step, 2^L times the eye's, and each opacity for that step:
   * 1 - (1 - a)^(2^L), by squaring in double. */
  memcpy(tab, xl->tf_tab, (size_t)RF_TF_TABLE * 4 * sizeof *tab);
  for (int i = 0; i < RF_TF_TABLE; i++) {
    double q = 1.0 - (double)tab[4 * i + 3];
    for (int l = 0; l < L; l++) q *= q;
    tab[4 * i + 3] = (float)(1.0 - q);
  }
  xl->tf_tab = xl->own_tab = tab;
  xl->dt = s->step * (double)(1 << L);
  return RF_OK;
}

void rf__light_level_ctx_free(rf__ctx *xl) {
  free(xl->own_tab);
  free(xl->half);
  xl->own_tab = NULL;
  xl->half = NULL;
}

int rf__light_upstream(const rf__ctx *x, const int64_t node[3], double v[3]) {
  const int a = x->laxis;
  const int64_t pa = node[a] + x->lstep;
  if (pa < 0 || pa >= x->ln[a]) return 0;
  for (int b = 0; b < 3; b++) {
    v[b] = b == a ? (double)(pa * x->lres) : (double)(node[b] * x->lres) + x->lslope[b];
    if (!(v[b] >= -0.5 && v[b] < (double)x->g.dims[b] - 0.5)) return 0;
  }
  return 1;
}

int32_t rf__light_seg_samples(const rf__ctx *x, const int64_t node[3]) {
  const int a = x->laxis;
  const int64_t m = x->lstep > 0 ? x->ln[a] - 1 - node[a] : node[a];
  const double h = x->ltq / x->dt;
  return (int32_t)(floor((double)(m + 1) * h) - floor((double)m * h));
}

int rf__light_start(const rf__ctx *x, const rf__raydir *rd, const int64_t node[3], rf__ray *r) {
  double o[3], v[3];
  for (int a = 0; a < 3; a++) o[a] = ((double)(node[a] * x->lres) + 0.5) * x->g.spacing[a];
  int hit = rf__ray_start_dir(x, r, o, rd);
  r->rgba[0] = 1.0f;
  if (!hit) return 0;
  if (rf__light_upstream(x, node, v)) {
    /* The segment: samples k = 1 .. rf__light_seg_samples (the last one
     * about where the ray meets the next plane). */
    double tcap = ((double)rf__light_seg_samples(x, node) + 0.5) * x->dt;
    if (tcap < r->texit) {
      r->texit = tcap;
      int32_t kc = rf__kb(x, tcap);
      if (r->kend > kc) r->kend = kc;
    }
  }
  int32_t kfirst = r->k < 1 ? 1 : r->k;
  if (rf__kb(x, r->texit) <= kfirst) return 0;
  if (r->k < 1) { /* the node's own sample is not its shadow */
    while (r->kend <= 1)
      if (!rf__ray_step(x, r)) return 0;
    if (r->k < 1) r->k = 1;
  }
  return 1;
}

void rf__light_combine(const rf__ctx *x, float *T, void *grid) {
  const int a = x->laxis, b = a == 0 ? 1 : 0, c = a == 2 ? 1 : 2;
  const int64_t ln[3] = {x->ln[0], x->ln[1], x->ln[2]};
  const int64_t st[3] = {1, ln[0], ln[0] * ln[1]};
  for (int64_t i = 0; i < ln[a]; i++) {
    int64_t node[3];
    node[a] = x->lstep > 0 ? ln[a] - 1 - i : i; /* from the light's side */
    for (node[c] = 0; node[c] < ln[c]; node[c]++)
      for (node[b] = 0; node[b] < ln[b]; node[b]++) {
        double v[3];
        if (!rf__light_upstream(x, node, v)) continue;
        int64_t j[2][2];
        float f[2];
        const int ax[2] = {b, c};
        for (int e = 0; e < 2; e++) {
          const int64_t n = ln[ax[e]];
          double u = v[ax[e]] / (double)x->lres;
          u = u < 0.0 ? 0.0 : u > (double)(n - 1) ? (double)(n - 1) : u;
          int64_t i0 = (int64_t)u;
          if (i0 > n - 2) i0 = n > 1 ? n - 2 : 0;
          f[e] = n > 1 ? (float)(u - (double)i0) : 0.0f;
          j[e][0] = i0;
          j[e][1] = n > 1 ? i0 + 1 : i0;
        }
        const int64_t pa = (node[a] + x->lstep) * st[a];
        const float *P = T + pa;
#define RF__UP(p, q) P[j[0][p] * st[b] + j[1][q] * st[c]]
        float up = (1.0f - f[1]) * ((1.0f - f[0]) * RF__UP(0, 0) + f[0] * RF__UP(1, 0)) +
                   f[1] * ((1.0f - f[0]) * RF__UP(0, 1) + f[0] * RF__UP(1, 1));
#undef RF__UP
        T[node[0] + st[1] * node[1] + st[2] * node[2]] *= up;
      }
  }
  /* In blocks through a small buffer, in ascending order: block i's bytes
   * [2i, 2i + 2m) hold floats below i, or the block's own, already read. */
  const int64_t nn = ln[0] * ln[1] * ln[2];
  uint16_t q[1024];
  for (int64_t i = 0; i < nn; i += 1024) {
    const int64_t m = nn - i < 1024 ? nn - i : 1024;
    for (int64_t j = 0; j < m; j++) q[j] = rf__light_quant(T[i + j]);
    memcpy((unsigned char *)grid + 2 * i, q, (size_t)m * sizeof q[0]);
  }
}

static inline __attribute__((always_inline)) uint32_t
light_span(const rf__ctx *x, const rf_cell_ref *cell, rf__ray *r, int *done, const int unused,
           const int dt) {
  (void)unused;
  const int D = x->g.cell_dim, E = x->g.cell, G = x->g.ghost;
  const ptrdiff_t RS = (ptrdiff_t)cell->row_stride, PS = (ptrdiff_t)cell->plane_stride;
  const void *cv = cell->data;
  int64_t base[3];
  for (int a = 0; a < 3; a++) base[a] = (int64_t)r->c[a] * E - G + RF__FIX_BIAS;
  float T = r->rgba[0];
  const int32_t k0 = r->k, kend = r->kend;
  int32_t k = k0;
  *done = 0;
#define RF__CELL_AT(i, j, kk) rf__ld(cv, dt, off + (i) + RS * (j) + PS * (kk))
  while (k < kend) {
    float f[3], v8[8];
    ptrdiff_t off = 0, mul[3] = {1, RS, PS};
    for (int a = 0; a < 3; a++) {
      uint64_t u = rf__fix_at(r, a, k);
      int64_t li = rf__fix_corner(u) - base[a];
      li = li < 0 ? 0 : li > D - 2 ? D - 2 : li;
      off += (ptrdiff_t)li * mul[a];
      f[a] = rf__fix_frac(u);
    }
    RF__GATHER_VALUES(RF__CELL_AT, 0, 0, 0, v8);
    T *= 1.0f - rf__tf_alpha(x, rf__trilerp(v8, f));
    k++;
    if (T < RF__LIGHT_ZERO) {
      *done = 1;
      break;
    }
  }
#undef RF__CELL_AT
  r->rgba[0] = T;
  r->k = k;
  return (uint32_t)(k - k0);
}

uint32_t rf__light_span(const rf__ctx *x, const rf_cell_ref *cell, rf__ray *r, int *done) {
  RF__BY_TYPE(light_span, cell, 0, x, cell, r, done)
}

uint64_t rf__light_rays_one(const rf__ctx *x, const rf_cell_ref *cell, rf__ray *const *rays,
                            int64_t n, int *done) {
  uint64_t s = 0;
  for (int64_t i = 0; i < n; i++) s += rf__light_span(x, cell, rays[i], &done[i]);
  return s;
}

/* ---- the light sweep ---- */

/* Whether node's segment (it has an upstream) lies in skipped cells only:
 * every cell the box around its samples, widened by a hundredth of a voxel,
 * touches is empty. Then its ray would find no cell to sample and its T is
 * 1, so no ray is started. */
static int seg_in_empty(const rf__ctx *x, const int64_t node[3]) {
  if (!x->empty) return 0;
  const double t1 = ((double)rf__light_seg_samples(x, node) + 0.5) * x->dt;
  int64_t lo[3], hi[3];
  for (int a = 0; a < 3; a++) {
    const double sp = x->g.spacing[a];
    const double p0 = ((double)(node[a] * x->lres) + 0.5) * sp, p1 = p0 + t1 * x->light_dir[a];
    const double a0 = (p0 < p1 ? p0 : p1) - 0.01 * sp, a1 = (p0 < p1 ? p1 : p0) + 0.01 * sp;
    lo[a] = (int64_t)floor(a0 / x->cw[a]);
    hi[a] = (int64_t)floor(a1 / x->cw[a]);
    if (lo[a] < 0) lo[a] = 0;
    if (hi[a] > x->g.ncells[a] - 1) hi[a] = x->g.ncells[a] - 1;
    if (lo[a] > hi[a]) return 0;
  }
  int32_t c[3];
  for (c[2] = (int32_t)lo[2]; c[2] <= hi[2]; c[2]++)
    for (c[1] = (int32_t)lo[1]; c[1] <= hi[1]; c[1]++)
      for (c[0] = (int32_t)lo[0]; c[0] <= hi[0]; c[0]++)
        if (!x->empty[rf__cell_id(x, c)]) return 0;
  return 1;
}

static rf_status await(rf__worker *w, int slot, int *arrived) {
  rf_status s = RF_OK;
  rf__held *h = w->held;
  while (s == RF_OK && h->state[slot] != RF__SLOT_READY) {
    int n = 0;
    s = rf__wait_arrivals(w, arrived, h->C, &n);
    for (int i = 0; s == RF_OK && i < n; i++)
      if (arrived[i] >= 0 && arrived[i] < h->C) h->state[arrived[i]] = RF__SLOT_READY;
  }
  return s;
}

/* The resolution level the worker's light sweep reads: L in the light
 * context of a coarser level, else 0. */
static int sweep_level(const rf__worker *w) {
  return w->x.on_light_level ? w->x.s->shadow_level : 0;
}

/* The stored cell c for the active position: home in place, else held from
 * before, else loaded now into a slot of the worker's (a cell the sweep is
 * done with goes first). *slot is the slot to release, or -1. */
static rf_status cell_data(rf__worker *w, int64_t c, const rf__ftbl *ft, int64_t a,
                           const uint8_t *nopin, int *arrived, uint8_t *loads,
                           rf_cell_ref *data, int *slot) {
  rf__held *h = w->held;
  *slot = -1;
  if (w->home[c]) return rf__prov_home_ref(w->prov, w->x.g.cell_dim, c, data);
  int s = h->slot_of[c];
  if (s < 0) {
    s = rf__held_victim(h, nopin, ft->pos, a + 1);
    if (s < 0) return RF_EPROVIDER;
    if (h->state[s] == RF__SLOT_FREE) {
      if (++w->slots_in_use > w->peak_slots) w->peak_slots = w->slots_in_use;
    } else {
      h->slot_of[h->cell[s]] = -1;
    }
    w->st->light_fetches++;
    if (loads[c]++) w->st->light_refetches++;
    rf_status st = rf__held_fetch(h, w->prov, &w->x.g, sweep_level(w), s, c);
    if (st != RF_OK) return st;
  }
  *slot = s;
  rf_status st = await(w, s, arrived);
  *data = h->req[s].ref;
  return st;
}

/* The light rays alive: a pool of ray slots, grown on demand, with the node
 * each one serves, the cell lists' links and a free list. */
typedef struct lpool {
  rf__ray *rays;
  int32_t *node, *next, *free;
  rf__ray **batch;
  int *done;
  int32_t cap, nfree, used;
} lpool;

static int32_t lpool_get(lpool *p) {
  if (p->nfree) return p->free[--p->nfree];
  if (p->used == p->cap) {
    if (p->cap > INT32_MAX / 2) return -1;
    int32_t cap = p->cap ? 2 * p->cap : 4096;
    rf__ray *r = rf__realloc(p->rays, (size_t)cap * sizeof *r);
    if (r) p->rays = r;
    int32_t *n = rf__realloc(p->node, (size_t)cap * sizeof *n);
    if (n) p->node = n;
    int32_t *nx = rf__realloc(p->next, (size_t)cap * sizeof *nx);
    if (nx) p->next = nx;
    int32_t *f = rf__realloc(p->free, (size_t)cap * sizeof *f);
    if (f) p->free = f;
    rf__ray **b = rf__realloc(p->batch, (size_t)cap * sizeof *b);
    if (b) p->batch = b;
    int *d = rf__realloc(p->done, (size_t)cap * sizeof *d);
    if (d) p->done = d;
    if (!r || !n || !nx || !f || !b || !d) return -1;
    p->cap = cap;
  }
  return p->used++;
}

static void lpool_free(lpool *p) {
  free(p->rays);
  free(p->node);
  free(p->next);
  free(p->free);
  free(p->batch);
  free(p->done);
}

/* Per axis, the nodes whose position lies in each cell layer: layer c holds
 * nodes [lo[c], lo[c + 1]) (positions outside the box go to the end
 * layers). */
static int64_t *node_layers(const rf__ctx *x, int a) {
  const int64_t nc = x->g.ncells[a];
  int64_t *lo = rf__malloc((size_t)(nc + 1) * sizeof *lo);
  if (!lo) return NULL;
  int64_t i = 0;
  for (int64_t c = 0; c < nc; c++) {
    lo[c] = i;
    while (i < x->ln[a]) {
      int64_t cc =
          (int64_t)floor(((double)(i * x->lres) + 0.5) * x->g.spacing[a] / x->cw[a]);
      if (cc > c && c < nc - 1) break;
      i++;
    }
  }
  lo[nc] = x->ln[a];
  return lo;
}

/* ---- grids shared and kept ---- */

rf__lgrid *rf__lgrid_new(int64_t nodes, int refs) {
  rf__lgrid *g = rf__malloc(sizeof *g + (size_t)nodes * sizeof(float));
  if (g) g->refs = refs;
  return g;
}

float *rf__lgrid_segments(rf__lgrid *g) { return (float *)(void *)g->v; }

rf__lgrid *rf__lgrid_finish(const rf__ctx *x, rf__lgrid *g) {
  const int64_t nn = x->ln[0] * x->ln[1] * x->ln[2];
  rf__light_combine(x, rf__lgrid_segments(g), g->v);
  /* A shrink has no failure to report (a grid that could not shrink is still
   * the grid), so it bypasses the allocator seam whose failures the tests
   * inject. */
  rf__lgrid *k = realloc(g, sizeof *g + (size_t)nn * sizeof g->v[0]);
  return k ? k : g;
}

void rf__lgrid_unref(rf__lgrid *g) {
  if (g && __atomic_sub_fetch(&g->refs, 1, __ATOMIC_ACQ_REL) == 0) free(g);
}

void rf__light_keep_free(rf__light_keep *k) {
  rf__lgrid_unref(k->grid);
  free(k->tf_tab);
  memset(k, 0, sizeof *k);
}

/* What this render's light grid is a function of, besides the table: the
 * cells (provider, dims, spacing), the opacities (range, step) and the light
 * (direction, spacing R). */
static void key_of(const rf__worker *w, rf__light_key *k) {
  const rf__ctx *x = &w->x;
  memset(k, 0, sizeof *k);
  k->prov = w->prov;
  k->lres = x->lres;
  k->level = sweep_level(w);
  k->dt = x->dt;
  k->tf_lo = x->tf_lo;
  k->tf_inv = x->tf_inv;
  for (int a = 0; a < 3; a++) {
    k->dims[a] = x->g.dims[a];
    k->ln[a] = x->ln[a];
    k->spacing[a] = x->g.spacing[a];
    k->dir[a] = x->light_dir[a];
  }
}

#define RF__TF_TAB_BYTES ((size_t)RF_TF_TABLE * 4 * sizeof(float))

static int keep_matches(const rf__light_keep *k, const rf__worker *w) {
  rf__light_key now;
  key_of(w, &now);
  return k->grid && memcmp(&k->key, &now, sizeof now) == 0 &&
         memcmp(k->tf_tab, w->x.tf_tab, RF__TF_TAB_BYTES) == 0;
}

/* An empty keep takes the reference to grid over; 0 if it could not. */
static int keep_take(rf__light_keep *k, const rf__worker *w, rf__lgrid *grid) {
  if (!(k->tf_tab = rf__malloc(RF__TF_TAB_BYTES))) return 0;
  memcpy(k->tf_tab, w->x.tf_tab, RF__TF_TAB_BYTES);
  key_of(w, &k->key);
  k->grid = grid;
  return 1;
}

/* ---- the light sweep shared by a render's threads ---- */

rf_status rf__light_share_init(rf__light_share *sh, int workers) {
  memset(sh, 0, sizeof *sh);
  sh->workers = workers;
  if (pthread_mutex_init(&sh->lock, NULL) != 0) return RF_ETHREAD;
  if (pthread_cond_init(&sh->cond, NULL) != 0) {
    pthread_mutex_destroy(&sh->lock);
    return RF_ETHREAD;
  }
  sh->live = 1;
  return RF_OK;
}

void rf__light_share_fail(rf__light_share *sh) {
  pthread_mutex_lock(&sh->lock);
  sh->failed = 1;
  pthread_cond_broadcast(&sh->cond);
  pthread_mutex_unlock(&sh->lock);
}

void rf__light_share_free(rf__light_share *sh) {
  if (!sh->live) return;
  pthread_cond_destroy(&sh->cond);
  pthread_mutex_destroy(&sh->lock);
  if (!sh->handed) free(sh->grid); /* the segments of a sweep that did not finish */
  memset(sh, 0, sizeof *sh);
}

/* Wait, under sh->lock, until every worker has arrived; the last one runs
 * last(sh, w) first. RF_EABORT if a worker failed or the render was
 * cancelled before the meeting completed. */
static rf_status share_meet(rf__light_share *sh, rf__worker *w,
                            void (*last)(rf__light_share *, const rf__worker *)) {
  const unsigned gen = sh->gen;
  if (++sh->arrived == sh->workers) {
    if (last) last(sh, w);
    sh->arrived = 0;
    sh->gen++;
    pthread_cond_broadcast(&sh->cond);
    return RF_OK;
  }
  while (sh->gen == gen && !sh->failed && !rf__cancelled(w)) {
    struct timespec ts;
    clock_gettime(CLOCK_REALTIME, &ts);
    ts.tv_nsec += 20 * 1000 * 1000; /* a cancel is seen within 20 ms */
    if (ts.tv_nsec >= 1000000000L) {
      ts.tv_sec++;
      ts.tv_nsec -= 1000000000L;
    }
    pthread_cond_timedwait(&sh->cond, &sh->lock, &ts);
  }
  return sh->gen != gen ? RF_OK : RF_EABORT;
}

/* After the first meeting, if anyone must sweep: the segments' array, in
 * the grid's room. */
static void share_plan(rf__light_share *sh, const rf__worker *w) {
  if (!sh->need) return;
  sh->grid = rf__lgrid_new(w->x.ln[0] * w->x.ln[1] * w->x.ln[2], sh->workers);
  if (!sh->grid) {
    sh->status = RF_ENOMEM;
    return;
  }
  sh->seg = rf__lgrid_segments(sh->grid);
}

/* The cells whose nodes worker `me` of W computes: slabs of cell layers
 * across the axis with the most layers (ties to the later axis), dealt in
 * turn, about four a worker. A slab's segments read its own cells and only
 * at its upstream face a neighbour's, so each worker loads about 1/W of
 * the cells the sweep needs. It depends on the grid alone, so every worker
 * (thread or rank) computes the same partition. */
static uint8_t *owned_cells(const rf__ctx *x, int W, int me) {
  const int *n = x->g.ncells;
  int a = 2;
  for (int b = 1; b >= 0; b--)
    if (n[b] > n[a]) a = b;
  int64_t t = n[a] / (4 * (int64_t)W);
  if (t < 1) t = 1;
  uint8_t *mine = rf__malloc((size_t)x->g.cells_total);
  if (!mine) return NULL;
  const int64_t div = a == 0 ? 1 : a == 1 ? (int64_t)n[0] : (int64_t)n[0] * n[1];
  for (int64_t c = 0; c < x->g.cells_total; c++)
    mine[c] = ((c / div) % n[a] / t) % W == me;
  return mine;
}

/* After the second meeting: every segment is in, the planes are combined
 * once, into the grid every worker reads. */
static void share_combine(rf__light_share *sh, const rf__worker *w) {
  if (sh->status != RF_OK) return;
  sh->grid = rf__lgrid_finish(&w->x, sh->grid);
  sh->seg = NULL;
  sh->handed = 1; /* each worker now holds one of its references */
}

static rf_status light_sweep(rf__worker *w, const uint8_t *mine, float *seg);

/* The light sweep's segments, and how the workers share them: through
 * w->lshare (threads of one render), through the provider's sum (ranks), or
 * not at all (every node here). */
static rf_status light_run(rf__worker *w, rf__light_keep *keep, rf__lgrid **grid_out) {
  rf__ctx *x = &w->x;
  *grid_out = NULL;
  if (!x->s->shadows) return RF_OK;
  const int64_t nn = x->ln[0] * x->ln[1] * x->ln[2];
  if (nn >= INT32_MAX) return RF_ERANGE;
  double t0 = rf__now();
  rf__light_share *sh = w->lshare;
  rf_status s = RF_OK;
  if (sh) {
    pthread_mutex_lock(&sh->lock);
    if (!(keep && keep_matches(keep, w))) sh->need = 1;
    s = share_meet(sh, w, share_plan);
    const int need = sh->need;
    if (s == RF_OK) s = sh->status;
    pthread_mutex_unlock(&sh->lock);
    if (s == RF_OK && !need) { /* every worker's kept grid serves */
      x->lgrid = keep->grid->v;
      return RF_OK;
    }
    if (keep) rf__light_keep_free(keep);
    uint8_t *mine = s == RF_OK ? owned_cells(x, sh->workers, w->worker) : NULL;
    if (s == RF_OK && !mine) s = RF_ENOMEM;
    if (s == RF_OK) s = light_sweep(w, mine, sh->seg);
    free(mine);
    if (s != RF_OK) {
      rf__light_share_fail(sh);
      return s;
    }
    pthread_mutex_lock(&sh->lock);
    s = share_meet(sh, w, share_combine);
    if (s == RF_OK) s = sh->status;
    rf__lgrid *g = s == RF_OK ? sh->grid : NULL;
    pthread_mutex_unlock(&sh->lock);
    if (s != RF_OK) return s;
    *grid_out = g;
  } else {
    /* Ranks that sum split the segments as threads do, and keep no grid (a
     * kept grid would have to match at every rank at once). */
    const rf_status can = rf__prov_sum_floats(w->prov, NULL, 0, x->s->workers);
    if (can == RF_EINVAL) return can; /* every worker sees it before any load */
    const int sums = can == RF_OK;
    if (sums) keep = NULL;
    if (keep && keep_matches(keep, w)) { /* the light is the same: no sweep */
      x->lgrid = keep->grid->v;
      return RF_OK;
    }
    if (keep) rf__light_keep_free(keep);
    rf__lgrid *g = rf__lgrid_new(nn, 1);
    float *seg = g ? rf__lgrid_segments(g) : NULL;
    uint8_t *mine = g && sums ? owned_cells(x, x->s->workers, w->worker) : NULL;
    s = g && (mine || !sums) ? RF_OK : RF_ENOMEM;
    if (s == RF_OK && sums) memset(seg, 0, (size_t)nn * sizeof *seg);
    if (s == RF_OK) s = light_sweep(w, mine, seg);
    free(mine);
    if (s == RF_OK && sums) s = rf__prov_sum_floats(w->prov, seg, nn, x->s->workers);
    if (s == RF_OK) g = rf__lgrid_finish(x, g);
    if (s != RF_OK) {
      rf__lgrid_unref(g);
      return s;
    }
    *grid_out = g;
  }
  x->lgrid = (*grid_out)->v;
  w->st->light_s = rf__now() - t0;
  if (keep && keep_take(keep, w, *grid_out)) *grid_out = NULL;
  return RF_OK;
}

/* The light from a coarser level L: the sweep runs in a worker of its own
 * over level L's grid, whose cells the provider serves at level L (none of
 * them home), through slots of its own (the eye's slots keep level 0's
 * cells); the eye context reads the grid it makes. */
static rf_status level_run(rf__worker *w, rf__light_keep *keep, rf__lgrid **grid_out) {
  const rf_render_settings *s = w->x.s;
  const double t0 = rf__now();
  rf__worker wl = *w;
  rf__held lh;
  memset(&lh, 0, sizeof lh);
  memset(&wl.x, 0, sizeof wl.x);
  wl.held = &lh;
  wl.home = NULL;
  wl.slots_in_use = wl.peak_slots = 0;
  rf_status st = rf__light_level_ctx(&wl.x, &w->x.g, s);
  const size_t nc = (size_t)wl.x.g.cells_total;
  float *lo = NULL, *hi = NULL;
  if (st == RF_OK && s->skip_empty && (!(lo = rf__malloc(nc * sizeof *lo)) ||
                                       !(hi = rf__malloc(nc * sizeof *hi))))
    st = RF_ENOMEM;
  if (st == RF_OK) {
    rf_provider_level q;
    memset(&q, 0, sizeof q);
    q.level = s->shadow_level;
    q.grid = wl.x.g;
    q.lo = lo;
    q.hi = hi;
    st = rf_provider_control(w->prov, RF_PROVIDER_CTL_LEVEL, &q);
    /* the level's empty cells, as the eye's (render.c) */
    if (st == RF_OK && q.ranges && !(wl.x.empty = rf__malloc(nc))) st = RF_ENOMEM;
    for (size_t c = 0; st == RF_OK && wl.x.empty && c < nc; c++)
      wl.x.empty[c] = (uint8_t)rf_tf_range_is_empty(s->tf, lo[c], hi[c]);
  }
  free(lo);
  free(hi);
  if (st == RF_OK && !(wl.home = rf__calloc((size_t)wl.x.g.cells_total, 1))) st = RF_ENOMEM;
  wl.remote_cells = wl.x.g.cells_total;
  if (st == RF_OK) st = light_run(&wl, keep, grid_out);
  if (st == RF_OK) w->x.lgrid = wl.x.lgrid;
  if (st == RF_OK && w->st->light_s > 0) w->st->light_s = rf__now() - t0; /* the level's set-up too */
  if (wl.peak_slots > w->peak_slots) w->peak_slots = wl.peak_slots;
  /* No load is out: a sweep that fails first lets its loads requested
   * ahead land, and a back-end reports a failure only once its running
   * loads are done. */
  rf__held_free(&lh);
  free(wl.home);
  free(wl.x.empty);
  rf__light_level_ctx_free(&wl.x);
  return st;
}

rf_status rf__light_run(rf__worker *w, rf__light_keep *keep, rf__lgrid **grid_out) {
  *grid_out = NULL;
  if (!w->x.s->shadows) return RF_OK;
  return w->x.s->shadow_level > 0 ? level_run(w, keep, grid_out) : light_run(w, keep, grid_out);
}

/* The light sweep's state at one worker. */
typedef struct lsweep {
  rf__worker *w;
  const uint8_t *mine;
  float *seg;
  int32_t *first;
  uint8_t *loads, *nopin;
  int64_t *layer[3];
  int *arrived;
  rf__ftbl ft;
  lpool pool;
  rf__raydir rd;
} lsweep;

/* The light rays of the nodes of the cell at FTBL position p (those the
 * worker owns), each linked to the first cell where it samples: that cell
 * or a later one in the order. */
static rf_status start_rays(lsweep *L, int64_t p) {
  rf__worker *w = L->w;
  rf__ctx *x = &w->x;
  const int64_t c = L->ft.cells[p];
  const int32_t cc[3] = {(int32_t)(c % x->g.ncells[0]),
                         (int32_t)((c / x->g.ncells[0]) % x->g.ncells[1]),
                         (int32_t)(c / (x->g.ncells[0] * x->g.ncells[1]))};
  if (L->mine && !L->mine[c]) return RF_OK;
  int64_t node[3];
  for (node[2] = L->layer[2][cc[2]]; node[2] < L->layer[2][cc[2] + 1]; node[2]++)
    for (node[1] = L->layer[1][cc[1]]; node[1] < L->layer[1][cc[1] + 1]; node[1]++)
      for (node[0] = L->layer[0][cc[0]]; node[0] < L->layer[0][cc[0] + 1]; node[0]++) {
        const int64_t id = node[0] + x->ln[0] * (node[1] + x->ln[1] * node[2]);
        double v[3];
        w->st->light_rays++;
        L->seg[id] = 1.0f;
        if (rf__light_upstream(x, node, v) && seg_in_empty(x, node)) continue;
        int32_t ir = lpool_get(&L->pool);
        if (ir < 0) return RF_ENOMEM;
        rf__ray *r = &L->pool.rays[ir];
        if (rf__light_start(x, &L->rd, node, r) && rf__ray_seek_fast(x, r)) {
          int64_t cn = rf__ray_cell(x, r);
          if (L->ft.pos[cn] < p) return RF_EPROVIDER; /* FTBL broken */
          L->pool.node[ir] = (int32_t)id;
          L->pool.next[ir] = L->first[cn];
          L->first[cn] = ir;
        } else {
          L->pool.free[L->pool.nfree++] = ir;
        }
      }
  return RF_OK;
}

/* Request-ahead: the non-home cells at positions (a, a + K] that light
 * rays already wait for (so the sweep will sample them), into free slots or
 * slots of cells the sweep is done with, pinned until they are active.
 * Each is needed and loaded once, so the counters keep their meaning. */
static rf_status request_ahead(lsweep *L, int64_t a, int K) {
  rf__worker *w = L->w;
  rf__held *h = w->held;
  for (int64_t p = a + 1; p <= a + K && p < L->ft.n; p++) {
    const int64_t c = L->ft.cells[p];
    if (L->first[c] < 0 || w->home[c] || h->slot_of[c] >= 0) continue;
    int s = rf__held_victim(h, L->nopin, L->ft.pos, a + 1);
    if (s < 0) return RF_OK; /* every slot pinned: the rest load when active */
    if (h->state[s] == RF__SLOT_FREE) {
      if (++w->slots_in_use > w->peak_slots) w->peak_slots = w->slots_in_use;
    } else {
      h->slot_of[h->cell[s]] = -1;
    }
    w->st->light_fetches++;
    if (L->loads[c]++) w->st->light_refetches++;
    L->nopin[s] = 1;
    rf_status st = rf__held_fetch(h, w->prov, &w->x.g, sweep_level(w), s, c);
    if (st != RF_OK) return st;
  }
  return RF_OK;
}

/* The segments of the nodes of the cells mine[] marks (NULL: every cell)
 * into seg[], by the light's ray-front; the other nodes' entries are left
 * as they are. */
static rf_status light_sweep(rf__worker *w, const uint8_t *mine, float *seg) {
  rf__ctx *x = &w->x;
  rf_worker_stats *st = w->st;
  const int64_t cells = x->g.cells_total;
  lsweep L;
  memset(&L, 0, sizeof L);
  L.w = w;
  L.mine = mine;
  L.seg = seg;
  L.first = rf__malloc((size_t)cells * sizeof *L.first);
  uint8_t *mark = rf__malloc((size_t)cells);
  L.loads = rf__calloc((size_t)cells, 1);
  for (int a = 0; a < 3; a++) L.layer[a] = node_layers(x, a);
  const int C = x->s->cache_cells;
  /* Slots beyond the active cell's hold cells requested ahead, at most 16. */
  const int K = C - 1 < 16 ? C - 1 : 16;
  L.nopin = rf__calloc((size_t)C, 1);
  L.arrived = rf__calloc((size_t)C, sizeof *L.arrived);
  rf__ray_dir(x, x->light_dir, &L.rd);
  rf_status s = L.first && mark && L.loads && L.layer[0] && L.layer[1] && L.layer[2] &&
                        L.nopin && L.arrived
                    ? RF_OK
                    : RF_ENOMEM;
  if (s == RF_OK) s = rf__held_bind(w->held, w->prov, &x->g, C, w->ct);
  if (s == RF_OK) {
    w->slots_in_use = (uint64_t)rf__held_count(w->held);
    if (w->slots_in_use > w->peak_slots) w->peak_slots = w->slots_in_use;
    rf__keyfn kf;
    memset(&kf, 0, sizeof kf);
    for (int a = 0; a < 3; a++) kf.sign[a] = L.rd.d[a] < 0 ? -1 : 1;
    /* Every cell has a place in the order: a node's ray starts when the
     * node's cell comes, skipped or not. */
    for (int64_t c = 0; c < cells; c++) {
      L.first[c] = -1;
      mark[c] = 1;
    }
    s = rf__ftbl_build(&L.ft, &x->g, &kf, mark);
  }
  /* One active cell at a time, in the light's FTBL order. The rays of the
   * nodes of the cells up to K positions ahead are started (only the rays
   * between their start and their end are alive), so that the cells they
   * wait for can be requested ahead; the active cell has every ray that
   * will sample it, since a ray only moves on in the order. */
  int64_t started = 0;
  for (int64_t a = 0; s == RF_OK && a < L.ft.n; a++) {
    for (; s == RF_OK && started < L.ft.n && started <= a + K; started++) s = start_rays(&L, started);
    const int64_t c = L.ft.cells[a];
    if (s != RF_OK || L.first[c] < 0) continue;
    if (rf__cancelled(w)) {
      s = RF_EABORT;
      break;
    }
    rf_cell_ref data;
    int slot = -1;
    s = cell_data(w, c, &L.ft, a, L.nopin, L.arrived, L.loads, &data, &slot);
    if (s == RF_OK && !w->home[c]) st->light_cells_needed++;
    /* The cell's light rays through the kernel's light batch, then each
     * relinked in list order. */
    rf__ray **batch = L.pool.batch;
    int64_t nb = 0;
    for (int32_t idr = L.first[c]; idr >= 0; idr = L.pool.next[idr]) batch[nb++] = &L.pool.rays[idr];
    L.first[c] = -1;
    if (s == RF_OK) st->light_samples += rf__light_rays(x, &data, batch, nb, L.pool.done);
    for (int64_t b = 0; s == RF_OK && b < nb; b++) {
      rf__ray *r = batch[b];
      const int32_t idr = (int32_t)(r - L.pool.rays);
      if (!L.pool.done[b] && rf__ray_advance(x, r)) {
        int64_t cn = rf__ray_cell(x, r);
        if (L.ft.pos[cn] <= a) {
          s = RF_EPROVIDER; /* FTBL broken */
          break;
        }
        L.pool.next[idr] = L.first[cn];
        L.first[cn] = idr;
      } else {
        seg[L.pool.node[idr]] = r->rgba[0];
        L.pool.free[L.pool.nfree++] = idr;
      }
    }
    if (slot >= 0) {
      rf__prov_release(w->prov, slot);
      w->held->used[slot] = ++w->held->clock;
      L.nopin[slot] = 0;
    }
    if (s == RF_OK && K > 0) s = request_ahead(&L, a, K);
    if (s == RF_OK) { /* let the provider serve its peers */
      int n = 0;
      s = rf__prov_poll(w->prov, L.arrived, C, &n);
      for (int i = 0; s == RF_OK && i < n; i++)
        if (L.arrived[i] >= 0 && L.arrived[i] < C) w->held->state[L.arrived[i]] = RF__SLOT_READY;
    }
  }
  if (s != RF_OK && w->held->C && L.arrived) {
    /* Loads requested ahead may still be out: let them land before the
     * slots can be freed (a back-end that fails has finished its running
     * loads before it says so). */
    for (int i = 0; i < C; i++) {
      rf__held *h = w->held;
      while (h->state[i] == RF__SLOT_INFLIGHT) {
        int n = 0;
        if (rf__prov_wait(w->prov, L.arrived, C, &n) != RF_OK) break;
        for (int j = 0; j < n; j++)
          if (L.arrived[j] >= 0 && L.arrived[j] < C) h->state[L.arrived[j]] = RF__SLOT_READY;
      }
      if (h->state[i] == RF__SLOT_INFLIGHT) break;
    }
    rf__held_flush(w->held);
  }
  rf__ftbl_free(&L.ft);
  lpool_free(&L.pool);
  for (int a = 0; a < 3; a++) free(L.layer[a]);
  free(L.first);
  free(mark);
  free(L.loads);
  free(L.nopin);
  free(L.arrived);
  return s;
}
