/* The advancing ray-front (Law & Yagel): one sweep per phase. Every ray of
 * the phase's frames is linked into the list of the first cell it samples;
 * the worker walks its FTBL with one active cell at a time, advances every
 * ray waiting there until it leaves the cell, and relinks it to its next
 * cell, which is always later in the FTBL. Non-home cells are requested up to
 * C cells ahead of the active one; once served a cell stays held (held.c)
 * until its slot is wanted, so no cell is loaded twice in a phase, at most C
 * are held whatever C is, and a later sweep uses the held cells it needs
 * without loading them again.
 *
 * A non-home cell is requested only if a live ray will still sample it, so
 * cells hidden behind opaque matter are never requested at all. That is
 * decided lazily, by a second front that runs ahead of the rays: every ray
 * has a marking cursor, a copy of its cell walk waiting in the pending list
 * of the first cell of its remaining path not yet decided. Deciding a cell
 * (in FTBL order, as the request window reaches it) moves every cursor
 * waiting there on to its next cell; the cell is needed iff one of them
 * belongs to a live ray. A ray that terminates just drops its cursor, so a
 * path is walked ahead only as far as requests look, and never walked back.
 * Invariant: every live ray's cursor waits at the first non-home cell of its
 * path at an FTBL position not yet decided. A home cell needs no decision,
 * so a cursor walks through home cells as through skipped ones (one table,
 * pass: a random branch per cell, but half the stops at two workers, each
 * a cursor line read again at the next decision). The decisions are those
 * of a cursor stopping at every cell: a ray live when a non-home cell is
 * decided was live at every decision before, so its cursor got there.
 *
 * Where a fetch is complete when it returns (shm hands over a view of the
 * resident cell: RF_PROVIDER_CTL_IMMEDIATE), requesting ahead hides no
 * latency, and the cursors' walk is pure cost (docs/design.md, "Fetching on
 * activation"). Then, and whenever rf_render_settings.fetch_ahead says
 * never, the sweep keeps no cursors and fetches the active cell when it
 * becomes active, if a ray waits in it: exactly the cells a ray samples, so
 * no fetch is wasted, and the same rays take the same samples. */
#include <math.h>
#include <sched.h>
#include <stdatomic.h>
#include <stdlib.h>
#include <sys/mman.h>

#include "engine.h"

/* A ray's marking cursor: the cell its walk ahead of the ray has reached,
 * and what that walk reads of the ray (origin, exit t, and the direction's
 * 1 / d and signs, a parallel frame's shared by all its rays), so moving a
 * cursor touches one cache line and never the ray. The rest of the walk's
 * state (the face t values) is a pure function of the cell, so it is
 * recomputed with the ray's own operations (rf__face_t, rf__walk_cross_at):
 * the same cells as the ray's walk. */
typedef struct cursor {
  int32_t c[3];
  int32_t next; /* pending-list link */
  double o[3];
  double texit;
  const double *inv_d; /* the frame's (parallel) or the ray's (perspective) */
  const int8_t *step;
} cursor;
_Static_assert(sizeof(cursor) == 64, "a cursor is one cache line (rf_render_ray_bytes counts 64)");

/* The cursor array, page-aligned (so each cursor is one line) and mapped
 * straight from the system: at 64 bytes a ray it is the sweep's largest
 * array after the rays, and unmapping it gives its pages back at once
 * instead of leaving them in a thread's malloc arena. */
/* Zeroed, page-aligned memory the system maps on first touch: the cursors,
 * and per-cell tables of a large grid that a render touches only where it
 * serves cells (calloc would zero them all first). NULL if it cannot. */
static void *zero_map(size_t bytes) {
  void *p = mmap(NULL, bytes ? bytes : 1, PROT_READ | PROT_WRITE, MAP_PRIVATE | MAP_ANONYMOUS,
                 -1, 0);
  return p == MAP_FAILED ? NULL : p;
}
static cursor *cursors_map(size_t n) { return zero_map(n * sizeof(cursor)); }
static void cursors_unmap(cursor *c, size_t n) {
  if (c) munmap(c, n * sizeof(cursor));
}

typedef struct sweep {
  rf__worker *w;
  rf__ray *rays;
  cursor *cur;        /* per ray (64-byte aligned: one line each) */
  rf__raydir *fdir;   /* per frame of the phase: a parallel view's direction */
  rf__raydir *pdir;   /* per ray: a perspective view's directions (pdir_cap) */
  size_t pdir_cap;
  int persp;          /* the phase's rays point into pdir */
  uint8_t *live;      /* per ray: not yet terminated or left the volume */
  int64_t nrays;
  size_t ray_cap;     /* the per-ray arrays' size, kept across the render's phases */
  int fdir_cap;
  int32_t *first_ray; /* per cell */
  int32_t *next_ray;  /* per ray: the list link (apart from the rays, so a
                       * cell's list is walked without touching them) */
  int32_t *pending;   /* per cell: cursors waiting for the cell's decision */
  uint8_t *mark;      /* per cell: in this worker's FTBL */
  uint8_t *pass;      /* per cell: skipped or home, so no cursor stops there */
  rf__ftbl ftbl;
  int C;
  rf__held *held;     /* the worker's slots, kept across sweeps (held.c) */
  uint8_t *pin;       /* per slot: the sweep still needs its cell (in flight or
                       * decided needed and not yet activated) */
  int npinned;
  int *arrived;       /* scratch for poll */
  int64_t next_req;   /* next FTBL position to consider requesting */
  rf__ray **batch;    /* the rays of the active cell (per ray of the phase) */
  rf__ray **batch_tmp; /* the batch sorted by samples left (swapped with batch) */
  int *batch_done;
  int32_t *batch_kend; /* per ray: its span's end while the kernel takes fewer */
  double dt_sure, t_sure; /* a cell spanning more than dt_sure before t_sure owns a sample */
  int on_act;         /* fetch on activation: no cursors, no window */
  int immediate;      /* the provider's fetches complete in fetch (shm) */
  int64_t early_cell; /* on activation, immediate: the next cell to serve, */
  int early_slot;     /* fetched while the active one is served (-1: none) */
  /* Skipping inside a cell (block_mask): per cell, its empty blocks, made
   * once the render has served it enough; nb blocks a side, bwords words:
   * the bits, then the box of its non-empty blocks (box_span). */
  uint64_t *bmask;    /* the worker's, or the render's shared table */
  _Atomic unsigned char *bstate; /* shared: per cell, rf__block_share's state */
  uint32_t *bseen;    /* per cell (zero_map): sample positions served before
                       * its mask, MASKED once the worker uses it */
  float *btmp;        /* the passes' ranges */
  int nb, bwords;
} sweep;

static void sweep_free(sweep *sw) {
  free(sw->rays);
  cursors_unmap(sw->cur, sw->ray_cap);
  free(sw->fdir);
  free(sw->pdir);
  free(sw->live);
  free(sw->first_ray);
  free(sw->next_ray);
  free(sw->pending);
  free(sw->mark);
  free(sw->pass);
  rf__ftbl_free(&sw->ftbl);
  free(sw->pin);
  free(sw->arrived);
  free(sw->batch);
  free(sw->batch_tmp);
  free(sw->batch_done);
  free(sw->batch_kend);
  if (!sw->bstate) free(sw->bmask); /* a shared table is the render's */
  if (sw->bseen) munmap(sw->bseen, (size_t)sw->w->x.g.cells_total * sizeof *sw->bseen);
  free(sw->btmp);
}

static void link_ray(sweep *sw, int64_t id) {
  rf__ray *r = &sw->rays[id];
  int64_t c = rf__ray_cell(&sw->w->x, r);
  sw->next_ray[id] = sw->first_ray[c];
  sw->first_ray[c] = (int32_t)id;
}

/* Move a cursor on to the next cell of its ray's path, *cell: the walk of
 * rf__ray_step and rf__ray_seek, cell for cell, keeping a cell that owns a
 * sample, rf__kb(t_out) > rf__kb(t_in), and is neither skipped nor home
 * (pass; the first cell, where the cursor starts, may be home). A cell the ray
 * crosses over more than a step (and not so far out that rounding could
 * matter) owns one for certain, so most cells cost no division. 0 if the
 * path has no such cell left. */
static int cursor_next(const sweep *sw, cursor *u, int64_t *cell) {
  const rf__ctx *x = &sw->w->x;
  const uint8_t *pass = sw->pass;
  double tn[3], tin;
  for (int a = 0; a < 3; a++) tn[a] = rf__face_t_at(x, u->o, u->inv_d, u->step, u->c, a);
  while (rf__walk_cross_at(x, u->o, u->inv_d, u->step, u->texit, u->c, tn, &tin)) {
    int64_t c = rf__cell_id(x, u->c);
    if (pass[c]) continue;
    double tout = rf__walk_tout(u->texit, tn);
    if ((tout - tin > sw->dt_sure && tout < sw->t_sure) || rf__kb(x, tout) > rf__kb(x, tin)) {
      *cell = c;
      return 1;
    }
  }
  return 0;
}

static void cursor_link(sweep *sw, int32_t id, int64_t c) {
  sw->cur[id].next = sw->pending[c];
  sw->pending[c] = id;
}

/* Start ray id's cursor at the ray's first cell. With every cell home no
 * decision is ever asked for: no cursor at all. */
static void cursor_start(sweep *sw, int64_t id) {
  const rf__ray *r = &sw->rays[id];
  int64_t c = rf__ray_cell(&sw->w->x, r);
  sw->live[id] = 1;
  if (!sw->w->remote_cells || sw->on_act) return;
  cursor *u = &sw->cur[id];
  memcpy(u->c, r->c, sizeof r->c);
  memcpy(u->o, r->o, sizeof r->o);
  u->texit = r->texit;
  u->inv_d = r->dir->inv_d;
  u->step = r->dir->step;
  cursor_link(sw, (int32_t)id, c);
}

/* Decide the cell at FTBL position p: move every cursor waiting there on to
 * the next cell of its ray's path; *needed tells whether a live ray will
 * still sample the cell. Cursors of dead rays are dropped. */
static rf_status decide(sweep *sw, int64_t p, int *needed) {
  int64_t c = sw->ftbl.cells[p];
  int32_t id = sw->pending[c];
  *needed = 0;
  sw->pending[c] = -1;
  while (id >= 0) {
    int32_t nxt = sw->cur[id].next;
    int64_t cn;
    if (sw->live[id]) {
      *needed = 1;
      if (cursor_next(sw, &sw->cur[id], &cn)) {
        if (sw->ftbl.pos[cn] <= p) return RF_EPROVIDER; /* FTBL broken */
        cursor_link(sw, id, cn);
      }
    }
    id = nxt;
  }
  return RF_OK;
}

/* Set up every ray of frames [f0, f0+nf) at this worker. */
static rf_status setup_rays(sweep *sw, int f0, int nf) {
  rf__worker *w = sw->w;
  const rf__ctx *x = &w->x;
  int W = x->s->width;
  size_t cap = (size_t)nf * (size_t)w->nrows * (size_t)W;
  if (cap < 1) cap = 1;
  /* The arrays of the render's earlier phases are used again when they are
   * large enough: a phase then touches no fresh page (no page faults, no
   * zeroing by the kernel). */
  if (cap > sw->ray_cap || !sw->rays) {
    free(sw->rays);
    free(sw->batch);
    free(sw->batch_tmp);
    free(sw->batch_done);
    free(sw->batch_kend);
    cursors_unmap(sw->cur, sw->ray_cap);
    free(sw->live);
    free(sw->next_ray);
    sw->rays = malloc(cap * sizeof *sw->rays);
    sw->batch = malloc(cap * sizeof *sw->batch);
    sw->batch_tmp = malloc(cap * sizeof *sw->batch_tmp);
    sw->batch_done = malloc(cap * sizeof *sw->batch_done);
    sw->batch_kend = malloc(cap * sizeof *sw->batch_kend);
    /* cursors only where a decision is ever asked for (cursor_start) */
    sw->cur = w->remote_cells && !sw->on_act ? cursors_map(cap) : NULL;
    sw->live = malloc(cap);
    sw->next_ray = malloc(cap * sizeof *sw->next_ray);
    sw->ray_cap = cap;
    if (!sw->rays || !sw->batch || !sw->batch_tmp || !sw->batch_done || !sw->batch_kend ||
        (w->remote_cells && !sw->on_act && !sw->cur) || !sw->live || !sw->next_ray)
      return RF_ENOMEM; /* sweep_free frees what was allocated (ray_cap long) */
  }
  if (nf > sw->fdir_cap) {
    free(sw->fdir);
    sw->fdir = malloc((size_t)nf * sizeof *sw->fdir);
    sw->fdir_cap = sw->fdir ? nf : 0;
    if (!sw->fdir) return RF_ENOMEM;
  }
  for (int f = f0; f < f0 + nf; f++) {
    rf_camera cam;
    rf__view v;
    rf__raydir *rd = &sw->fdir[f - f0]; /* a parallel view's rays share their direction */
    rf__frame_camera(x->s, f, &cam);
    rf__view_setup(&v, &cam, &x->g, W, x->s->height);
    sw->persp = v.perspective; /* every frame of a phase has the same projection */
    if (v.perspective && sw->pdir_cap < cap) { /* a direction per ray, as long as it */
      free(sw->pdir);
      sw->pdir = malloc(cap * sizeof *sw->pdir);
      sw->pdir_cap = sw->pdir ? cap : 0;
      if (!sw->pdir) return RF_ENOMEM;
    }
    /* Pixels in pairs, started together (rf__ray_start_dir2), each then
     * taking the next free slot: when the first is not kept, the second
     * moves down into its slot (with its direction, in a perspective view,
     * so that ray id's direction is pdir[id]). */
    for (int ri = 0; ri < w->nrows; ri++) {
      const int row = w->rows[ri];
      for (int px = 0; px < W; px += 2) {
        const int two = px + 1 < W;
        double o[2][3], d[2][3];
        rf__ray *r1 = &sw->rays[sw->nrays + 1];
        rf__raydir *q0 = v.perspective ? &sw->pdir[sw->nrays] : rd, *q1 = v.perspective ? q0 + 1 : rd;
        rf__view_ray(&v, px, row, o[0], d[0]);
        if (v.perspective || (ri == 0 && px == 0)) rf__ray_dir(x, d[0], q0);
        int hits;
        if (two) {
          rf__view_ray(&v, px + 1, row, o[1], d[1]);
          if (v.perspective) rf__ray_dir(x, d[1], q1);
          hits = rf__ray_start_dir2(x, &sw->rays[sw->nrays], r1, o[0], o[1], q0, q1);
        } else {
          hits = rf__ray_start_dir(x, &sw->rays[sw->nrays], o[0], q0);
        }
        for (int l = 0; l <= two; l++) {
          rf__ray *r = &sw->rays[sw->nrays];
          if (l == 1 && r != r1) {
            *r = *r1;
            if (v.perspective) {
              sw->pdir[sw->nrays] = *q1;
              r->dir = &sw->pdir[sw->nrays];
            }
          }
          const int hit = hits >> l & 1;
          r->pixel = row * W + px + l;
          r->frame = f;
          if (hit) w->st->rays++;
          if (!hit || !rf__ray_seek_fast(x, r)) {
            rf__write_pixel(w, r);
            rf__progress(w, 1);
            continue;
          }
          link_ray(sw, sw->nrays);
          cursor_start(sw, sw->nrays++);
        }
      }
    }
  }
  return RF_OK;
}

static void mark_arrivals(sweep *sw, const int *slots, int n) {
  for (int i = 0; i < n; i++)
    if (slots[i] >= 0 && slots[i] < sw->C) sw->held->state[slots[i]] = RF__SLOT_READY;
}

static rf_status poll_once(sweep *sw) {
  int n = 0;
  rf_status s = rf__prov_poll(sw->w->prov, sw->arrived, sw->C, &n);
  if (s == RF_OK) mark_arrivals(sw, sw->arrived, n);
  return s;
}

static void pin(sweep *sw, int slot) {
  sw->pin[slot] = 1;
  sw->npinned++;
}

/* Load cell c into a slot: a free one, else the victim rf__held_victim
 * picks among the unpinned (a held cell the sweep is done with first). */
static rf_status fetch(sweep *sw, int64_t c) {
  rf__worker *w = sw->w;
  rf__held *h = sw->held;
  int slot = rf__held_victim(h, sw->pin, sw->ftbl.pos, sw->next_req);
  if (slot < 0) return RF_EPROVIDER; /* cannot happen: fewer than C are pinned */
  if (h->state[slot] == RF__SLOT_FREE) {
    if (++w->slots_in_use > w->peak_slots) w->peak_slots = w->slots_in_use;
  } else {
    h->slot_of[h->cell[slot]] = -1; /* evicted */
  }
  pin(sw, slot);
  w->st->fetches++;
  rf__tally_load(&w->tally, c);
  return rf__held_fetch(h, w->prov, &w->x.g, 0, slot, c);
}

/* Decide cells ahead along the FTBL while fewer than C slots are pinned;
 * fetch the needed non-home cells the worker does not hold. */
static rf_status request_ahead(sweep *sw) {
  rf__worker *w = sw->w;
  while (sw->npinned < sw->C && sw->next_req < sw->ftbl.n) {
    int needed;
    int64_t c = sw->ftbl.cells[sw->next_req];
    rf_status s = decide(sw, sw->next_req++, &needed);
    if (s != RF_OK) return s;
    if (w->home[c] || !needed) continue; /* resident, or no ray left */
    int held = sw->held->slot_of[c];
    if (held >= 0) { /* kept from an earlier sweep: no load */
      pin(sw, held);
      w->st->cache_hits++;
      continue;
    }
    s = fetch(sw, c);
    if (s != RF_OK) return s;
  }
  return RF_OK;
}

static rf_status await_slot(sweep *sw, int slot) {
  rf_status s = RF_OK;
  while (s == RF_OK && sw->held->state[slot] != RF__SLOT_READY) {
    int n = 0;
    s = rf__wait_arrivals(sw->w, sw->arrived, sw->C, &n);
    if (s == RF_OK) mark_arrivals(sw, sw->arrived, n);
  }
  return s;
}

/* A ray has left the active cell at FTBL position a (or terminated): link it
 * into its next cell's list, or write its pixel. */
static rf_status retire(sweep *sw, int64_t a, int32_t id, int done) {
  rf__worker *w = sw->w;
  const rf__ctx *x = &w->x;
  rf__ray *r = &sw->rays[id];
  if (!done && rf__ray_advance(x, r)) {
    if (sw->ftbl.pos[rf__ray_cell(x, r)] <= a) return RF_EPROVIDER; /* FTBL broken */
    link_ray(sw, id);
  } else {
    sw->live[id] = 0; /* its cursor is dropped when next met */
    rf__write_pixel(w, r);
    rf__progress(w, 1);
  }
  /* marks what has arrived meanwhile; an immediate provider's fetches are
   * marked by the await that follows each */
  return sw->immediate ? RF_OK : poll_once(sw);
}

/* ---- skipping inside a cell ---- */

enum { BLOCK = RF__BLOCK }; /* block edge in voxels */
#define MASKED UINT32_MAX /* sweep.bseen: the worker uses the cell's mask */

/* Running min and max with a NaN sticky (a range with a NaN is not empty). */
static inline float bmin(float a, float v) { return a != a || v != v ? NAN : v < a ? v : a; }
static inline float bmax(float a, float v) { return a != a || v != v ? NAN : v > a ? v : a; }

/* The range of ranges lo/hi[at + i stride] over i in block b's [4b, 4b + 5)
 * (clamped to D). */
static void span_range(const float *lo, const float *hi, size_t at, size_t stride, int b, int D,
                       float *a, float *h) {
  const int i1 = BLOCK * b + BLOCK + 1 < D ? BLOCK * b + BLOCK + 1 : D;
  float p = INFINITY, q = -INFINITY;
  for (int i = BLOCK * b; i < i1; i++) {
    p = bmin(p, lo[at + (size_t)i * stride]);
    q = bmax(q, hi[at + (size_t)i * stride]);
  }
  *a = p;
  *h = q;
}

/* What block_mask gathers: the mask, and the box of the non-empty blocks. */
typedef struct mask_out {
  const rf_tf *tf;
  uint64_t *mask;
  int nb, lo[3], hi[3];
} mask_out;

/* Block (bx, by, bz), of value range [a, h]: its bit if the tf calls that
 * range empty, else into the box. */
static inline void mask_block(mask_out *m, int bx, int by, int bz, float a, float h) {
  const int b = bx + m->nb * (by + m->nb * bz), p[3] = {bx, by, bz};
  if (rf_tf_range_is_empty(m->tf, a, h)) {
    m->mask[b >> 6] |= (uint64_t)1 << (b & 63);
    return;
  }
  for (int q = 0; q < 3; q++) {
    m->lo[q] = p[q] < m->lo[q] ? p[q] : m->lo[q];
    m->hi[q] = p[q] > m->hi[q] ? p[q] : m->hi[q];
  }
}

/* The block ranges of an integer type, in that type: along z, then y,
 * then x, each pass a loop along x that the compiler vectorises (the
 * float32 passes below go along x first, in float). A block's range is the
 * minimum and maximum over the same voxel box either way, and these values
 * convert to float exactly and in order, so the ranges, and the mask, are
 * those the float passes would give. Block b's box: [4b, 4b + 5) on y and
 * z, and on x its pairs' voxels, [min(4b, D - 2), 4b + 5), each clamped to
 * D. tmp holds 2 D^2 + 2 D values. */
#define RF__INT_BLOCKS(NAME, T)                                                              \
  static void NAME(const rf_cell_ref *cell, int D, void *tmp, mask_out *m) {                 \
    const int nb = m->nb;                                                                    \
    const ptrdiff_t rs = (ptrdiff_t)cell->row_stride, ps = (ptrdiff_t)cell->plane_stride;    \
    T *zl = (T *)tmp, *zh = zl + (size_t)D * D, *yl = zh + (size_t)D * D, *yh = yl + D;      \
    for (int bz = 0; bz < nb; bz++) {                                                        \
      const int z0 = BLOCK * bz, z1 = z0 + BLOCK + 1 < D ? z0 + BLOCK + 1 : D;               \
      for (int y = 0; y < D; y++) { /* zl, zh: per (y, x), the range over z */              \
        T *ol = zl + (size_t)y * D, *oh = zh + (size_t)y * D;                                \
        const T *p = (const T *)cell->data + ps * z0 + rs * y;                               \
        for (int i = 0; i < D; i++) ol[i] = oh[i] = p[i];                                    \
        for (int z = z0 + 1; z < z1; z++) {                                                  \
          p = (const T *)cell->data + ps * z + rs * y;                                       \
          for (int i = 0; i < D; i++) {                                                      \
            ol[i] = p[i] < ol[i] ? p[i] : ol[i];                                             \
            oh[i] = p[i] > oh[i] ? p[i] : oh[i];                                             \
          }                                                                                  \
        }                                                                                    \
      }                                                                                      \
      for (int by = 0; by < nb; by++) { /* yl, yh: per x, the range over y too */           \
        const int y0 = BLOCK * by, y1 = y0 + BLOCK + 1 < D ? y0 + BLOCK + 1 : D;             \
        memcpy(yl, zl + (size_t)y0 * D, (size_t)D * sizeof *yl);                             \
        memcpy(yh, zh + (size_t)y0 * D, (size_t)D * sizeof *yh);                             \
        for (int y = y0 + 1; y < y1; y++) {                                                  \
          const T *l = zl + (size_t)y * D, *h = zh + (size_t)y * D;                          \
          for (int i = 0; i < D; i++) {                                                      \
            yl[i] = l[i] < yl[i] ? l[i] : yl[i];                                             \
            yh[i] = h[i] > yh[i] ? h[i] : yh[i];                                             \
          }                                                                                  \
        }                                                                                    \
        for (int bx = 0; bx < nb; bx++) { /* and over x */                                  \
          const int x0 = BLOCK * bx < D - 2 ? BLOCK * bx : D - 2,                            \
                    x1 = BLOCK * bx + BLOCK + 1 < D ? BLOCK * bx + BLOCK + 1 : D;            \
          T a = yl[x0], h = yh[x0];                                                          \
          for (int i = x0 + 1; i < x1; i++) {                                                \
            a = yl[i] < a ? yl[i] : a;                                                       \
            h = yh[i] > h ? yh[i] : h;                                                       \
          }                                                                                  \
          mask_block(m, bx, by, bz, (float)a, (float)h);                                     \
        }                                                                                    \
      }                                                                                      \
    }                                                                                        \
  }
RF__INT_BLOCKS(int_blocks_u8, uint8_t)
RF__INT_BLOCKS(int_blocks_u16, uint16_t)
RF__INT_BLOCKS(int_blocks_i16, int16_t)
#undef RF__INT_BLOCKS

/* The block ranges of float32 cells: three separable passes, along x per
 * row, then y, then z, in float, NaN-sticky. tmp holds 2 (D^2 nb + D nb^2 +
 * D) floats. */
static void float_blocks(const rf_cell_ref *cell, int D, float *tmp, mask_out *m) {
  const int nb = m->nb;
  const ptrdiff_t RS = (ptrdiff_t)cell->row_stride, PS = (ptrdiff_t)cell->plane_stride;
  float *xlo = tmp, *xhi = xlo + (size_t)D * D * nb;
  float *ylo = xhi + (size_t)D * D * nb, *yhi = ylo + (size_t)D * nb * nb;
  /* along x: the range of each voxel pair (i, i + 1) first, then a block's
   * [4b, 4b + 5) as the pairs at 4b, 4b + 2 and 4b + 3 (or fewer at the
   * box's end). A NaN anywhere in a row keeps every block of that row (less
   * skipping, never a wrong one) */
  float *plo = yhi + (size_t)D * nb * nb, *phi = plo + D;
  for (int z = 0; z < D; z++)
    for (int y = 0; y < D; y++) {
      const float *row = (const float *)cell->data + RS * y + PS * z;
      int nan = 0;
      for (int i = 0; i + 1 < D; i++) {
        const float p = row[i], q = row[i + 1];
        plo[i] = p < q ? p : q;
        phi[i] = p > q ? p : q;
        nan |= p != p;
      }
      nan |= row[D - 1] != row[D - 1];
      float *rlo = xlo + ((size_t)z * D + (size_t)y) * (size_t)nb, *rhi = rlo + (xhi - xlo);
      for (int b = 0; b < nb; b++) {
        const int i0 = BLOCK * b, last = D - 2; /* pairs start at 0 .. D - 2 */
        float a = plo[i0 < last ? i0 : last], h = phi[i0 < last ? i0 : last];
        for (int j = i0 + 2; j <= i0 + 3 && j <= last; j++) {
          a = plo[j] < a ? plo[j] : a;
          h = phi[j] > h ? phi[j] : h;
        }
        rlo[b] = nan ? NAN : a;
        rhi[b] = nan ? NAN : h;
      }
    }
  for (int z = 0; z < D; z++) /* along y: per z, the x blocks' ranges */
    for (int by = 0; by < nb; by++)
      for (int bx = 0; bx < nb; bx++) {
        const size_t to = ((size_t)z * nb + (size_t)by) * (size_t)nb + (size_t)bx;
        span_range(xlo, xhi, (size_t)z * D * nb + (size_t)bx, (size_t)nb, by, D, &ylo[to],
                   &yhi[to]);
      }
  for (int bz = 0; bz < nb; bz++) /* along z */
    for (int by = 0; by < nb; by++)
      for (int bx = 0; bx < nb; bx++) {
        float a, h;
        span_range(ylo, yhi, (size_t)by * nb + (size_t)bx, (size_t)nb * nb, bz, D, &a, &h);
        mask_block(m, bx, by, bz, a, h);
      }
}

/* The empty blocks of cell (docs/design.md, "Skipping inside a cell"), bit
 * bx + nb (by + nb bz) of mask. Block b of the cell box (BLOCK voxels a side
 * from the box's corner) holds the lower corner of every sample whose
 * footprint lies in voxels [BLOCK b, BLOCK b + BLOCK + 1) on each axis,
 * clamped to the box as the kernels clamp; it is empty when the tf maps that
 * range of values to zero opacity (rf_tf_range_is_empty: a sample there
 * would add nothing and leave the ray's transmittance as it was). */
static void block_mask(const sweep *sw, const rf_cell_ref *cell, uint64_t *mask) {
  const rf__ctx *x = &sw->w->x;
  const int D = x->g.cell_dim;
  mask_out m = {x->s->tf, mask, sw->nb, {sw->nb, sw->nb, sw->nb}, {-1, -1, -1}};
  memset(mask, 0, (size_t)sw->bwords * sizeof *mask);
  switch (cell->dtype) {
  case RF_DTYPE_UINT8: int_blocks_u8(cell, D, sw->btmp, &m); break;
  case RF_DTYPE_UINT16: int_blocks_u16(cell, D, sw->btmp, &m); break;
  case RF_DTYPE_INT16: int_blocks_i16(cell, D, sw->btmp, &m); break;
  default: float_blocks(cell, D, sw->btmp, &m); break;
  }
  /* the box word: lo and hi + 1 per axis, a byte each (lo > hi: no block) */
  uint64_t box = 0;
  for (int q = 0; q < 3; q++)
    box |= (uint64_t)(uint8_t)m.lo[q] << (8 * q) | (uint64_t)(uint8_t)(m.hi[q] + 1) << (8 * q + 24);
  mask[sw->bwords - 1] = box;
}

/* The samples of r's span in its cell whose block lies in the box of the
 * cell's non-empty blocks (the mask's last word): [*k0, *k1), empty if
 * *k0 >= *k1. Outside that run every sample is in an empty block, so it
 * would add nothing (docs/design.md, "Skipping inside a cell"). On each
 * axis a sample's block is monotone in k (its fixed-point position is, and
 * so is the clamp to the box), so the samples inside the box's slab are one
 * run, found by integer division of fixed-point positions, exactly. A
 * slab's bound the clamp could reach (the box's first block at 0, its last
 * at the cell's end) bounds nothing. */
static void box_span(const sweep *sw, uint64_t box, const int64_t base[3], const rf__ray *r,
                     int32_t *k0, int32_t *k1) {
  const int64_t D2 = sw->w->x.g.cell_dim - 2;
  int64_t from = r->k, to = r->kend; /* [from, to) */
  for (int a = 0; a < 3 && from < to; a++) {
    const int lo = (int)(box >> (8 * a) & 255), hi1 = (int)(box >> (8 * a + 24) & 255);
    if (lo >= hi1) { /* no non-empty block */
      to = from;
      break;
    }
    /* inside on a: corner >= c0 (if lo > 0) and corner < c1 (if BLOCK hi1 <= D2) */
    const int has0 = lo > 0, has1 = (int64_t)BLOCK * hi1 <= D2;
    const uint64_t u0 = (uint64_t)(base[a] + (int64_t)BLOCK * lo) << RF__FIX_BITS,
                   u1 = (uint64_t)(base[a] + (int64_t)BLOCK * hi1) << RF__FIX_BITS;
    const uint64_t u = rf__fix_at(r, a, r->k);
    const int64_t du = r->dir->du[a];
    const uint64_t d = (uint64_t)(du < 0 ? -du : du);
    /* sample k + j is at u + j du: going up, the first at or past v; going
     * down, the last at or past v */
#define RF__UP_TO(v) (r->k + (int64_t)(((v) - u + d - 1) / d))
#define RF__DOWN_TO(v) (r->k + (int64_t)((u - (v)) / d))
    if (du > 0) {
      if (has0 && u < u0 && RF__UP_TO(u0) > from) from = RF__UP_TO(u0);
      if (has1 && u >= u1) to = from;
      else if (has1 && RF__UP_TO(u1) < to) to = RF__UP_TO(u1);
    } else if (du < 0) {
      if (has0 && u < u0) to = from;
      else if (has0 && RF__DOWN_TO(u0) + 1 < to) to = RF__DOWN_TO(u0) + 1;
      if (has1 && u >= u1 && RF__DOWN_TO(u1) + 1 > from) from = RF__DOWN_TO(u1) + 1;
    } else if ((has0 && u < u0) || (has1 && u >= u1)) {
      to = from;
    }
#undef RF__UP_TO
#undef RF__DOWN_TO
  }
  *k0 = (int32_t)from;
  *k1 = (int32_t)(to > from ? to : from);
}

/* Cell c's mask, for a worker that wants it now: made here, or (a shared
 * table) by the first worker to want it, the others waiting until it is. */
static void want_mask(sweep *sw, int64_t c, const rf_cell_ref *data) {
  uint64_t *mask = sw->bmask + (size_t)c * (size_t)sw->bwords;
  unsigned char none = 0;
  if (!sw->bstate || atomic_compare_exchange_strong(&sw->bstate[c], &none, 1)) {
    block_mask(sw, data, mask);
    sw->w->st->block_masks++;
    if (sw->bstate) atomic_store_explicit(&sw->bstate[c], 2, memory_order_release);
    return;
  }
  while (atomic_load_explicit(&sw->bstate[c], memory_order_acquire) != 2) sched_yield();
}

/* Axis a of skip_empty_blocks at sample k: the block index of the sample's
 * corner (clamped to [0, d2]), and the first sample after k whose index
 * differs (INT64_MAX: none can, the clamp holds it). */
static inline int64_t block_axis(const rf__ray *r, int a, int64_t k, int64_t base, int64_t d2,
                                 int64_t *next) {
  const uint64_t u = rf__fix_at(r, a, (int32_t)k);
  int64_t q = rf__fix_corner(u) - base;
  q = q < 0 ? 0 : q > d2 ? d2 : q;
  const int64_t bq = q / BLOCK, du = r->dir->du[a];
  const double inv = r->dir->inv_du[a];
  *next = INT64_MAX;
  if (du > 0 && bq < d2 / BLOCK) /* up to the next block's first voxel */
    *next = k + rf__steps_up(((uint64_t)(base + BLOCK * (bq + 1)) << RF__FIX_BITS) - u,
                             (uint64_t)du, inv);
  else if (du < 0 && bq > 0) /* down below the block's own first voxel */
    *next = k + 1 + rf__steps_down(u - ((uint64_t)(base + BLOCK * bq) << RF__FIX_BITS),
                                   (uint64_t)-du, inv);
  return bq;
}

/* Move ray r on past the samples at the start of its span in the cell whose
 * footprint's block is empty: they would add nothing, so the samples it
 * takes, and its bits, are those it would have had. base: the cell box's
 * corner in biased voxels.
 *
 * A walk over the blocks, not the samples: on axis a the sample's block
 * index (its corner, clamped to [0, D - 2], over BLOCK) is monotone in k,
 * so from sample k it stays the same up to the sample where the corner
 * reaches the next block's first voxel (going up) or leaves the block's
 * first voxel (going down), found exactly by rf__steps_up / _down; no
 * change is due past the last block up or the first down (the clamp holds
 * the index there). The block of samples [k, the first change on any axis)
 * is one block, so one mask test decides them all. */
static void skip_empty_blocks(const sweep *sw, const uint64_t *mask, const int64_t base[3],
                              rf__ray *r) {
  const int64_t D2 = sw->w->x.g.cell_dim - 2;
  const int nb = sw->nb;
  int64_t k = r->k;
  const int64_t kend = r->kend;
  if (k >= kend) return;
  int64_t bq[3], kn[3];
  for (int a = 0; a < 3; a++) bq[a] = block_axis(r, a, k, base[a], D2, &kn[a]);
  for (;;) {
    const int64_t b = bq[0] + nb * (bq[1] + nb * bq[2]);
    if (!(mask[b >> 6] >> (b & 63) & 1)) break;
    int64_t m = kn[0] < kn[1] ? kn[0] : kn[1];
    if (kn[2] < m) m = kn[2];
    if (m >= kend) {
      k = kend;
      break;
    }
    k = m;
    for (int a = 0; a < 3; a++)
      if (kn[a] == m) bq[a] = block_axis(r, a, k, base[a], D2, &kn[a]);
  }
  r->k = (int32_t)k;
}

/* A ray's bucket in a cell's batch: longest span first (64 and up together). */
enum { LEN_BUCKETS = 64 };
static inline int len_bucket(const rf__ray *r) {
  int32_t len = r->kend - r->k;
  return LEN_BUCKETS - 1 - (len < LEN_BUCKETS - 1 ? len : LEN_BUCKETS - 1);
}

/* Advance every ray waiting for the active cell at FTBL position a (the
 * kernel keeps its lanes full across the whole list), then retire each. */
static rf_status serve_cell(sweep *sw, int64_t a, const rf_cell_ref *data) {
  rf__worker *w = sw->w;
  int64_t c = sw->ftbl.cells[a], n = 0;
  rf_status s = RF_OK;
  const int persp = sw->persp;
  /* Rays are 136 bytes and a dense cell's batch is larger than the L2, so
   * their first lines (what the sort and the kernel read) are prefetched as
   * the list is walked, with a perspective ray's direction, and the rest
   * (what retire's walk reads) a few rays ahead of retire. Prefetches
   * change no bit. */
  for (int32_t id = sw->first_ray[c]; id >= 0; id = sw->next_ray[id]) {
    __builtin_prefetch(&sw->rays[id]);
    __builtin_prefetch((const char *)&sw->rays[id] + 64);
    if (persp) __builtin_prefetch(&sw->pdir[id]); /* each ray's own direction */
    sw->batch[n++] = &sw->rays[id];
  }
  sw->first_ray[c] = -1;
  if (n == 0) return RF_OK;
  rf__tally_sampled(&w->tally, c);
  if (sw->bmask && w->x.mixed[c] && sw->bseen[c] != MASKED) {
    /* A mask reads the cell's D^3 voxels, about what D^3 / 8 shaded
     * samples cost: wanted once the cell has served that many sample
     * positions at this worker, so a cell few rays cross (a large volume,
     * one frame) never pays for one (D^3 / 8 < MASKED) */
    uint64_t seen = sw->bseen[c];
    for (int64_t i = 0; i < n; i++) seen += (uint64_t)(sw->batch[i]->kend - sw->batch[i]->k);
    const int want = seen >= w->x.g.cell_values / 8;
    if (want) want_mask(sw, c, data);
    sw->bseen[c] = want ? MASKED : (uint32_t)seen;
  }
  const int clipped = sw->bmask && w->x.mixed[c] && sw->bseen[c] == MASKED;
  if (clipped) {
    /* each ray's samples outside the box of non-empty blocks, then its
     * leading empty blocks inside it, are not taken; its span's end comes
     * back after the kernel, for the walk on */
    uint64_t *mask = sw->bmask + (size_t)c * (size_t)sw->bwords;
    int64_t base[3];
    for (int a = 0; a < 3; a++)
      base[a] = (int64_t)sw->batch[0]->c[a] * w->x.g.cell - w->x.g.ghost + RF__FIX_BIAS;
    const uint64_t box = mask[sw->bwords - 1];
    for (int64_t i = 0; i < n; i++) {
      rf__ray *r = sw->batch[i];
      int32_t k0, k1;
      box_span(sw, box, base, r, &k0, &k1);
      sw->batch_kend[r - sw->rays] = r->kend;
      r->k = k0;
      r->kend = k1;
      skip_empty_blocks(sw, mask, base, r);
    }
  }
  /* Order the batch by samples left in the cell, so lanes that run together
   * leave together (the kernel refills a lane each time one leaves). */
  int64_t cnt[LEN_BUCKETS + 1] = {0};
  for (int64_t i = 0; i < n; i++) cnt[len_bucket(sw->batch[i]) + 1]++;
  for (int b = 0; b < LEN_BUCKETS; b++) cnt[b + 1] += cnt[b];
  for (int64_t i = 0; i < n; i++) sw->batch_tmp[cnt[len_bucket(sw->batch[i])]++] = sw->batch[i];
  rf__ray **sorted = sw->batch_tmp;
  sw->batch_tmp = sw->batch;
  sw->batch = sorted;
  if (clipped) w->x.cell_mask = sw->bmask + (size_t)c * (size_t)sw->bwords;
  w->st->samples += rf__sample_rays(&w->x, data, sw->batch, n, sw->batch_done);
  w->x.cell_mask = NULL;
  for (int64_t i = 0; s == RF_OK && i < n; i++) {
    if (i + 8 < n) {
      const rf__ray *q = sw->batch[i + 8];
      __builtin_prefetch((const char *)q + 128); /* o, the end */
      if (sw->batch_done[i + 8] && q->frame == w->px_frame) /* its pixel, to be written */
        __builtin_prefetch(w->px_base + 4 * (size_t)q->pixel, 1);
    }
    const int32_t id = (int32_t)(sw->batch[i] - sw->rays);
    if (clipped) sw->rays[id].k = sw->rays[id].kend = sw->batch_kend[id]; /* the span's end */
    s = retire(sw, a, id, sw->batch_done[i]);
  }
  if (s == RF_OK && sw->immediate) s = poll_once(sw); /* once a cell, not a ray */
  return s;
}

static rf_status prefetch_next(sweep *sw, int64_t a, int active_pinned);

/* On activation: the cell at FTBL position a is needed iff a ray waits in
 * it now (every ray that will sample it is linked there by now, as rays
 * only move on in the order). Load it, or take it held from an earlier
 * sweep (released when it was first served), serve it, and keep it held. */
static rf_status activate_now(sweep *sw, int64_t a, int64_t c) {
  rf__worker *w = sw->w;
  if (sw->first_ray[c] < 0) return RF_OK;
  int slot = sw->held->slot_of[c];
  const int early = c == sw->early_cell, load = early || slot < 0;
  rf_status s = RF_OK;
  if (early) { /* fetched, and pinned, while the cell before was served */
    slot = sw->early_slot;
    sw->early_cell = -1;
  } else if (load) {
    sw->next_req = a + 1; /* the victim: a cell this sweep is done with first */
    s = fetch(sw, c);
    if (s != RF_OK) return s;
    slot = sw->held->slot_of[c];
  } else {
    pin(sw, slot);
    w->st->cache_hits++;
  }
  s = await_slot(sw, slot);
  if (s == RF_OK) s = prefetch_next(sw, a, 1);
  if (s == RF_OK) s = serve_cell(sw, a, &sw->held->req[slot].ref);
  if (load) rf__prov_release(w->prov, slot);
  sw->pin[slot] = 0;
  sw->npinned--;
  sw->held->used[slot] = ++sw->held->clock;
  return s;
}

/* Prefetch the voxels of the next cell the sweep will serve (the first of
 * the next few FTBL positions where a ray waits), so that its rows arrive
 * while the active cell is served: a home cell, one held from before, or,
 * fetching on activation from a provider whose fetches are immediate, one
 * fetched now (a ray waits there, so it is needed: no fetch is wasted).
 * Called once the active cell's slot is pinned (active_pinned: it has one).
 * The early fetch leaves a slot for a cell the active one's rays may still
 * reach before that one. Prefetches change no bit. */
static rf_status prefetch_next(sweep *sw, int64_t a, int active_pinned) {
  rf__worker *w = sw->w;
  for (int64_t p = a + 1; p < sw->ftbl.n && p <= a + 4; p++) {
    const int64_t c = sw->ftbl.cells[p];
    if (sw->first_ray[c] < 0) continue;
    rf_cell_ref d;
    if (w->home[c]) {
      if (rf__prov_home_ref(w->prov, w->x.g.cell_dim, c, &d) != RF_OK) return RF_OK;
    } else {
      int slot = sw->held->slot_of[c];
      if (slot < 0 && sw->on_act && sw->immediate && sw->early_cell < 0 &&
          sw->npinned - active_pinned + 2 <= sw->C) {
        sw->next_req = a + 1; /* the victim: a cell this sweep is done with */
        rf_status s = fetch(sw, c);
        if (s == RF_OK) s = await_slot(sw, sw->held->slot_of[c]);
        if (s != RF_OK) return s;
        slot = sw->held->slot_of[c];
        sw->early_cell = c;
        sw->early_slot = slot;
      }
      if (slot < 0 || sw->held->state[slot] != RF__SLOT_READY) return RF_OK;
      d = sw->held->req[slot].ref;
    }
    const int D = w->x.g.cell_dim;
    const size_t vs = rf_dtype_size(d.dtype);
    for (int z = 0; z < D; z++)
      for (int y = 0; y < D; y++)
        __builtin_prefetch((const char *)d.data +
                           (size_t)(d.row_stride * y + d.plane_stride * z) * vs);
    return RF_OK;
  }
  return RF_OK;
}

static rf_status activate(sweep *sw, int64_t a) {
  rf__worker *w = sw->w;
  int64_t c = sw->ftbl.cells[a];
  rf_cell_ref data;
  rf_status s;
  if (w->home[c]) {
    if (sw->first_ray[c] < 0) return RF_OK;
    s = rf__prov_home_ref(w->prov, w->x.g.cell_dim, c, &data);
    if (s == RF_OK) s = prefetch_next(sw, a, 0);
    return s != RF_OK ? s : serve_cell(sw, a, &data);
  }
  if (sw->on_act) return activate_now(sw, a, c);
  int slot = sw->held->slot_of[c];
  if (slot < 0 || !sw->pin[slot]) /* not needed: no ray could reach it */
    return sw->first_ray[c] < 0 ? RF_OK : RF_EPROVIDER;
  s = await_slot(sw, slot);
  if (s == RF_OK) s = prefetch_next(sw, a, 1);
  if (s == RF_OK) s = serve_cell(sw, a, &sw->held->req[slot].ref);
  rf__prov_release(w->prov, slot);
  sw->pin[slot] = 0; /* the cell stays held, for a later sweep */
  sw->npinned--;
  sw->held->used[slot] = ++sw->held->clock;
  return s;
}

static rf_status layer_hooks(rf__worker *w, int phase, int f0, int64_t *next_layer,
                             int64_t upto, int64_t layers) {
  const rf_render_settings *s = w->x.s;
  for (; s->on_layer && *next_layer < upto; (*next_layer)++) {
    w->layer_calls++;
    if (s->on_layer(s->user, w->worker, phase, f0, (int)*next_layer, (int)layers)) {
      w->layer_aborted = 1;
      return RF_EABORT;
    }
  }
  return RF_OK;
}

/* ---- the block masks shared by a render's threads ---- */

rf_status rf__block_share_init(rf__block_share *sh) {
  memset(sh, 0, sizeof *sh);
  if (pthread_mutex_init(&sh->lock, NULL) != 0) return RF_ETHREAD;
  sh->live = 1;
  return RF_OK;
}

void rf__block_share_free(rf__block_share *sh) {
  if (!sh->live) return;
  pthread_mutex_destroy(&sh->lock);
  free(sh->mask);
  if (sh->state) munmap((void *)sh->state, (size_t)sh->cells * sizeof *sh->state);
  memset(sh, 0, sizeof *sh);
}

/* The shared table for n cells of words words each, sized by the first
 * worker to bind (every worker of a render has the same grid). */
static rf_status block_share_bind(rf__block_share *sh, int64_t n, int words, uint64_t **mask,
                                  _Atomic unsigned char **state) {
  rf_status st = RF_OK;
  pthread_mutex_lock(&sh->lock);
  if (!sh->cells) {
    sh->mask = malloc((size_t)n * (size_t)words * sizeof *sh->mask);
    sh->state = zero_map((size_t)n * sizeof *sh->state);
    if (sh->mask && sh->state) {
      sh->cells = n;
      sh->words = words;
    } else {
      free(sh->mask);
      if (sh->state) munmap((void *)sh->state, (size_t)n * sizeof *sh->state);
      sh->mask = NULL;
      sh->state = NULL;
      st = RF_ENOMEM;
    }
  } else if (sh->cells != n || sh->words != words) {
    st = RF_EINVAL;
  }
  *mask = sh->mask;
  *state = st == RF_OK ? sh->state : NULL;
  pthread_mutex_unlock(&sh->lock);
  if (st != RF_OK) *mask = NULL;
  return st;
}

/* What a sweep allocates once per render (its per-ray arrays grow in
 * setup_rays); each phase starts it afresh with sweep_begin. */
static rf_status sweep_alloc(sweep *sw, rf__worker *w) {
  int64_t n = w->x.g.cells_total;
  sw->w = w;
  sw->C = w->x.s->cache_cells;
  int now = 0;
  sw->immediate =
      rf_provider_control(w->prov, RF_PROVIDER_CTL_IMMEDIATE, &now) == RF_OK && now == 1;
  sw->on_act = w->x.s->fetch_ahead == RF_FETCH_AHEAD_NEVER ||
               (w->x.s->fetch_ahead == RF_FETCH_AHEAD_AUTO && sw->immediate);
  sw->held = w->held;
  /* fl(t/dt) is within 2^-52 t/dt of t/dt: below 2^33 steps, t_out - t_in >
   * dt (1 + 2^-16) puts the two quotients more than 1 apart. */
  sw->dt_sure = w->x.dt * (1.0 + 0x1p-16);
  sw->t_sure = w->x.dt * 0x1p33;
  sw->first_ray = malloc((size_t)n * sizeof *sw->first_ray);
  sw->pending = malloc((size_t)n * sizeof *sw->pending);
  sw->mark = malloc((size_t)n);
  sw->pass = malloc((size_t)n);
  sw->pin = calloc((size_t)sw->C, 1);
  sw->arrived = calloc((size_t)sw->C, sizeof *sw->arrived);
  if (!sw->first_ray || !sw->pending || !sw->mark || !sw->pass || !sw->pin || !sw->arrived)
    return RF_ENOMEM;
  for (int64_t c = 0; c < n; c++) sw->pass[c] = w->home[c] || (w->x.empty && w->x.empty[c]);
  const int D = w->x.g.cell_dim;
  if (w->x.mixed && D <= 68) { /* blocks for the cells that may hold empty ones */
    sw->nb = (D + BLOCK - 1) / BLOCK;
    sw->bwords = (sw->nb * sw->nb * sw->nb + 63) / 64 + 1; /* the mask, then its box */
    if (w->bshare) {
      rf_status st = block_share_bind(w->bshare, n, sw->bwords, &sw->bmask, &sw->bstate);
      if (st != RF_OK) return st;
    } else {
      sw->bmask = malloc((size_t)n * (size_t)sw->bwords * sizeof *sw->bmask);
    }
    sw->bseen = zero_map((size_t)n * sizeof *sw->bseen);
    sw->btmp = malloc(2 * ((size_t)D * D * sw->nb + (size_t)D * sw->nb * sw->nb + (size_t)D) *
                      sizeof(float));
    if (!sw->bmask || !sw->bseen || !sw->btmp) return RF_ENOMEM;
  }
  return RF_OK;
}

/* A phase's sweep: no ray, no list, no pin, no decision yet. */
static rf_status sweep_begin(sweep *sw) {
  rf__worker *w = sw->w;
  int64_t n = w->x.g.cells_total;
  rf_status st = rf__held_bind(sw->held, w->prov, &w->x.g, sw->C, w->ct);
  if (st != RF_OK) return st;
  w->slots_in_use = (uint64_t)rf__held_count(sw->held);
  if (w->slots_in_use > w->peak_slots) w->peak_slots = w->slots_in_use;
  memset(sw->pin, 0, (size_t)sw->C);
  sw->npinned = 0;
  sw->next_req = 0;
  sw->early_cell = -1;
  sw->early_slot = -1;
  sw->nrays = 0;
  for (int64_t c = 0; c < n; c++) {
    sw->first_ray[c] = sw->pending[c] = -1;
    /* The FTBL: every cell a ray could sample. A superset does no harm (a
     * cell no ray reaches is decided unneeded and activated with no rays),
     * and costs no walk. */
    sw->mark[c] = !(w->x.empty && w->x.empty[c]);
  }
  return RF_OK;
}

/* Render frames [f0, f0+nf) of one phase: one sweep. */
static rf_status rayfront_phase(sweep *sw, int phase, int f0, int nf) {
  rf__worker *w = sw->w;
  rf__keyfn kf;
  int64_t kmin, layers, next_layer = 0;
  rf_status s = sweep_begin(sw);
  if (s == RF_OK) s = setup_rays(sw, f0, nf);
  rf__frame_keyfn(w->x.s, &w->x.g, f0, &kf);
  rf__key_range(&kf, &w->x.g, &kmin, &layers);
  if (s == RF_OK) s = rf__ftbl_build(&sw->ftbl, &w->x.g, &kf, sw->mark);
  for (int64_t a = 0; s == RF_OK && a < sw->ftbl.n; a++) {
    if (rf__cancelled(w)) s = RF_EABORT;
    if (s == RF_OK) s = layer_hooks(w, phase, f0, &next_layer, sw->ftbl.key[a] - kmin, layers);
    if (s == RF_OK && !sw->on_act) s = request_ahead(sw);
    if (s == RF_OK) s = activate(sw, a);
  }
  if (s == RF_OK) s = layer_hooks(w, phase, f0, &next_layer, layers, layers);
  /* Drain anything still in flight (only after an error) before the slots go. */
  for (int i = 0; i < sw->C && sw->pin; i++)
    if (sw->held->state[i] == RF__SLOT_INFLIGHT) (void)await_slot(sw, i);
  if (s != RF_OK && sw->held) rf__held_flush(sw->held);
  rf__tally_phase_end(&w->tally, w->st);
  rf__ftbl_free(&sw->ftbl);
  return s;
}

/* Every frame of the render, phase by phase (frames sharing an FTBL order
 * share one sweep). */
/* Wave-layer hook calls a ray-front worker makes over the whole render. */
static uint64_t layer_calls_due(const rf__worker *w, const int *phase_of) {
  const rf_render_settings *s = w->x.s;
  uint64_t n = 0;
  for (int f = 0; f < s->frames; f++) {
    if (f > 0 && phase_of[f] == phase_of[f - 1]) continue;
    rf__keyfn kf;
    int64_t kmin, layers;
    rf__frame_keyfn(s, &w->x.g, f, &kf);
    rf__key_range(&kf, &w->x.g, &kmin, &layers);
    n += (uint64_t)layers;
  }
  return n;
}

rf_status rf__rayfront_run(rf__worker *w, const int *phase_of) {
  const rf_render_settings *s = w->x.s;
  rf_status st = RF_OK;
  int f0 = 0;
  sweep sw = {0};
  if (s->on_layer) w->layer_calls_total = layer_calls_due(w, phase_of);
  st = sweep_alloc(&sw, w);
  while (st == RF_OK && f0 < s->frames) {
    int nf = 1;
    while (f0 + nf < s->frames && phase_of[f0 + nf] == phase_of[f0]) nf++;
    st = rf__phase_begin(w, f0, nf);
    if (st == RF_OK) st = rayfront_phase(&sw, phase_of[f0], f0, nf);
    if (st == RF_OK) st = rf__phase_end(w, phase_of[f0], f0, nf);
    f0 += nf;
  }
  /* A worker that fails early tells the hook once, so a hook that makes the
   * workers meet can release the others instead of waiting forever. */
  if (st != RF_OK && s->on_layer && !w->layer_aborted && w->layer_calls < w->layer_calls_total)
    (void)s->on_layer(s->user, w->worker, -1, -1, -1, 0);
  sweep_free(&sw);
  return st;
}
