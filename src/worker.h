/* One worker's render: its state, the per-phase fetch accounting (tally.c),
 * the services every traversal shares (worker.c) and the traversals'
 * entry points, which render.c calls through its table. */
#ifndef RAYFRONT_WORKER_H
#define RAYFRONT_WORKER_H

#include <pthread.h>
#include <stdatomic.h>
#include <string.h>

#include "provider_calls.h"
#include "ray.h"

/* ---- phases done by every thread of rf_render_threads (worker.c) ---- */
/* rf_render_settings.on_phase: the last worker to finish a phase calls the
 * hook (phases in order, one call at a time); a worker starts a phase only
 * once the phase two before it is out, so at most two phases' frames are
 * held. Indexed by a phase's first frame. */
typedef struct rf__phase_sync {
  pthread_mutex_t lock;
  pthread_cond_t cond;
  const rf_render_settings *s;
  int workers;
  int *done, *nframes, *phase; /* per first frame: workers done, the phase's frames, its number */
  int next;                    /* first frame of the next phase to hand to the hook */
  int announcing;
  int failed;                  /* a worker or the hook failed: everyone stops */
} rf__phase_sync;

rf_status rf__phase_sync_init(rf__phase_sync *p, const rf_render_settings *s);
void rf__phase_sync_fail(rf__phase_sync *p);
void rf__phase_sync_free(rf__phase_sync *p);

/* ---- per-phase fetch accounting (tally.c) ---- */
typedef struct rf__tally {
  uint32_t *loads;   /* per cell: loads this phase */
  uint8_t *sampled;  /* per cell: a sample was taken this phase */
  int32_t *touched;  /* cells with loads or samples this phase */
  int64_t ntouched;
} rf__tally;

rf_status rf__tally_init(rf__tally *t, int64_t cells);
void rf__tally_free(rf__tally *t);
void rf__tally_load(rf__tally *t, int64_t cell);
void rf__tally_sampled(rf__tally *t, int64_t cell);
/* Close a phase: add cells_needed, wasted and refetches to st, reset. */
void rf__tally_phase_end(rf__tally *t, rf_worker_stats *st);

/* ---- the cells a worker holds (held.c) ---- */
enum { RF__SLOT_FREE = 0, RF__SLOT_INFLIGHT = 1, RF__SLOT_READY = 2 };

typedef struct rf__held {
  int C;                /* slots */
  const rf_provider *prov; /* what the cells came from: another means a flush */
  int64_t cells_total;
  size_t cell_values;
  rf_dtype dtype;       /* the cells' type (rf__prov_cell_type) */
  size_t slot_bytes;    /* cell_values voxels of it */
  void **buf;           /* per slot: slot_bytes, allocated on first use */
  rf_cell_request *req; /* per slot: its load, alive until reported; req[i].ref
                         * is where the cell is once the slot is ready (buf, or
                         * the back-end's own memory) */
  int *state;           /* per slot: RF__SLOT_* */
  int64_t *cell;        /* per slot: the cell held or loading, -1 */
  uint64_t *used;       /* per slot: when last served (a clock) */
  int32_t *slot_of;     /* per cell: its slot, -1 */
  uint64_t clock;
} rf__held;

/* Make h hold C slots for cells of g from prov: kept as they are if they
 * match, else emptied and reallocated. Loads cut short are dropped. */
rf_status rf__held_bind(rf__held *h, const rf_provider *prov, const rf_grid *g, int C,
                        rf_dtype t);
/* Start loading cell c into slot (free, or a victim whose cell the caller
 * has unlinked): its buffer allocated on first use, the slot in flight. */
rf_status rf__held_fetch(rf__held *h, rf_provider *prov, const rf_grid *g, int level, int slot,
                         int64_t c);
void rf__held_flush(rf__held *h);
void rf__held_free(rf__held *h);
int rf__held_count(const rf__held *h);
/* The slot to load into next: a free one; else the unpinned cell the sweep
 * is done with (FTBL position pos[cell] < next, or absent: pos -1), least
 * recently served; else the unpinned cell it will use last. -1 if every slot
 * is pinned. */
int rf__held_victim(const rf__held *h, const uint8_t *pinned, const int32_t *pos,
                    int64_t next);
rf__held *rf__cell_cache_held(rf_cell_cache *c);

/* A light grid (16-bit T per node), shared by every worker of a render
 * that reads it and by the caches that keep it: freed with its last
 * reference. */
typedef struct rf__lgrid {
  int refs;             /* atomic */
  uint16_t v[];
} rf__lgrid;
/* A grid with room for a float per node: the segments' T
 * (rf__lgrid_segments) until rf__lgrid_finish combines them into the grid
 * in place and gives the rest back. */
rf__lgrid *rf__lgrid_new(int64_t nodes, int refs);
float *rf__lgrid_segments(rf__lgrid *g);
rf__lgrid *rf__lgrid_finish(const rf__ctx *x, rf__lgrid *g);
void rf__lgrid_unref(rf__lgrid *g); /* accepts NULL */

/* A light grid kept between renders through an rf_cell_cache (light.c): the
 * grid and everything it is a function of (the key, built zeroed so that
 * two keys compare with memcmp, and the transfer function's table). */
typedef struct rf__light_key {
  const rf_provider *prov;
  int64_t dims[3], ln[3];
  double spacing[3], dir[3], dt;
  int lres, level;
  float tf_lo, tf_inv;
} rf__light_key;
typedef struct rf__light_keep {
  rf__lgrid *grid;      /* NULL: none kept */
  rf__light_key key;
  float *tf_tab;        /* RF_TF_TABLE * 4 floats */
} rf__light_keep;
rf__light_keep *rf__cell_cache_light(rf_cell_cache *c);
void rf__light_keep_free(rf__light_keep *k);

/* The light sweep shared by the threads of rf_render_threads (light.c;
 * docs/design.md, "The light sweep"): each node's segment is computed by
 * one worker, the one whose slab of cells holds the node, into one array;
 * the last worker to finish combines the planes into one grid that every
 * worker reads. Two meetings: the first agrees whether any worker must
 * sweep (a kept grid serves only if every worker's matches), the second
 * waits for every segment. */
typedef struct rf__light_share {
  pthread_mutex_t lock;
  pthread_cond_t cond;
  int live;             /* initialised */
  int workers, arrived;
  unsigned gen;         /* meetings completed */
  int failed;           /* a worker failed: nobody waits any more */
  int need;             /* some worker has no matching kept grid */
  rf_status status;     /* what the last arriver's work came to */
  float *seg;           /* per node: its segment's T, in grid's room */
  rf__lgrid *grid;      /* the grid, one reference per worker */
  int handed;           /* the grid was combined and its references taken */
} rf__light_share;
rf_status rf__light_share_init(rf__light_share *sh, int workers);
void rf__light_share_fail(rf__light_share *sh);
void rf__light_share_free(rf__light_share *sh);

/* The block masks shared by the threads of rf_render_threads (rayfront.c;
 * docs/design.md, "Skipping inside a cell"). A cell's mask is a function of
 * its voxels and the transfer function alone, so the one a worker makes
 * serves every worker. Per cell, state goes 0 (none) -> 1 (being made) ->
 * 2 (made): the first worker to want the mask makes it, and a worker that
 * wants it while it is being made waits (the maker cannot fail or block).
 * Each worker still decides by its own count when it wants a mask, so its
 * samples are those it would take alone. The first worker to bind sizes
 * the table. */
typedef struct rf__block_share {
  pthread_mutex_t lock;
  int live;             /* initialised */
  int64_t cells;        /* the table's cells (0: not yet sized) */
  int words;            /* words per mask */
  uint64_t *mask;       /* cells * words */
  _Atomic unsigned char *state;
} rf__block_share;
rf_status rf__block_share_init(rf__block_share *sh);
void rf__block_share_free(rf__block_share *sh);

/* rf_render_threads_cached with a table of block masks that the caller
 * keeps between renders (the lasting renderer), or NULL for the render's
 * own. A kept table must be for this grid and for a tf that calls the same
 * ranges empty (rf__tf_empty_sig); its masks are what block_mask makes, so
 * they change no bit and no sample count, only who makes them. */
rf_status rf__render_threads(const rf_render_settings *s, rf_provider **provs,
                             rf_cell_cache **caches, rf__block_share *kept, rf_image *img,
                             rf_worker_stats *per_worker);

/* ---- traversals ---- */
typedef struct rf__worker {
  rf__ctx x;
  rf_provider *prov;
  int worker;
  rf_image *img;
  rf_worker_stats *st;
  rf__tally tally;
  uint8_t *home;        /* per cell: 1 if home at this worker */
  int64_t remote_cells; /* cells not home at this worker */
  int32_t *rows;        /* the worker's rows */
  int nrows;
  uint64_t progress_done, progress_total;
  double stall_s;
  double t0; /* the render's start (rf__now), for first_phase_s */
  uint64_t slots_in_use, peak_slots;
  uint64_t layer_calls, layer_calls_total; /* wave hooks made / due */
  int layer_aborted;                       /* a hook asked to stop */
  rf__held *held;       /* the ray-front's cells, kept across sweeps */
  rf_dtype ct;          /* the cells' type (rf__prov_cell_type) */
  rf__phase_sync *psync;                   /* rf_render_threads with on_phase, else NULL */
  rf__light_share *lshare;                 /* rf_render_threads with shadows, W > 1 */
  rf__block_share *bshare;                 /* rf_render_threads, W > 1, else NULL */
  int px_frame;     /* rf__write_pixel: the frame px_base is of (-1: none), */
  float *px_base;   /* reset at each phase's start (its frames' memory is new) */
} rf__worker;

/* The traversals' entry points: render every frame at worker w, phase_of[f]
 * giving each frame's phase (rf_render_phases). The ray-front sweeps each
 * phase's frames together (rayfront.c); a baseline renders frame by frame
 * with an LRU cache that lives across phases (traverse.c). */
rf_status rf__rayfront_run(rf__worker *w, const int *phase_of);
rf_status rf__baseline_run(rf__worker *w, const int *phase_of);
/* The light sweep (light.c): with shadows, the light grid of the whole
 * volume, by a ray-front in the light's order through the worker's slots.
 * *grid is a reference the caller drops (rf__lgrid_unref), or NULL when keep
 * (an rf_cell_cache's, or NULL) holds a grid made from the same volume,
 * transfer function, step, light and spacing R, which is used instead (no
 * sweep, the light counters 0) or takes the new one over. The workers of a
 * w->lshare, or of a provider that sums over its workers
 * (RF_PROVIDER_CTL_SUM_FLOATS), split the segments between them. */
rf_status rf__light_run(rf__worker *w, rf__light_keep *keep, rf__lgrid **grid);
/* Pixel order of a traversal over the whole screen, restricted to the
 * worker's rows: n pixel indices in *out (caller frees). */
rf_status rf__pixel_order(rf_traversal t, int width, int height, const uint8_t *row_mine,
                          int32_t **out, int64_t *n);

/* ---- worker services (worker.c) ---- */
/* 1 once the caller asked to stop (rf_render_settings.cancel). */
static inline int rf__cancelled(const rf__worker *w) {
  const volatile int *c = w->x.s->cancel;
  if (w->psync && __atomic_load_n(&w->psync->failed, __ATOMIC_RELAXED)) return 1;
  return c && __atomic_load_n(c, __ATOMIC_RELAXED) != 0;
}

/* A traversal calls these around each phase's frames [f0, f0 + nf): begin
 * holds them in a streamed image; end hands a phase every worker has done
 * to on_phase (rf_render_threads only) and may wait for the others. */
rf_status rf__phase_begin(rf__worker *w, int f0, int nf);
rf_status rf__phase_end(rf__worker *w, int phase, int f0, int nf);

/* Wait for any slot arrival, accounting stall time. */
rf_status rf__wait_arrivals(rf__worker *w, int *slots, int max, int *n);
/* A finished ray's colour into its pixel: inline, with the frame's memory
 * looked up once per frame, not per pixel. */
static inline void rf__write_pixel(rf__worker *w, const rf__ray *r) {
  if (r->frame != w->px_frame) {
    w->px_base = rf_image_frame(w->img, r->frame);
    w->px_frame = r->frame;
  }
  memcpy(w->px_base + 4 * (size_t)r->pixel, r->rgba, 4 * sizeof(float));
}
/* Count finished pixels, telling on_progress every 4096 and at the end:
 * inline, as it runs once per pixel. */
static inline void rf__progress(rf__worker *w, uint64_t add) {
  const rf_render_settings *s = w->x.s;
  w->progress_done += add;
  if (s->on_progress && (w->progress_done % 4096 == 0 || w->progress_done == w->progress_total))
    s->on_progress(s->user, w->worker, w->progress_done, w->progress_total);
}

#endif
