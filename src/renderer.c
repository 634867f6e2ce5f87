/* The lasting renderer (rayfront/renderer.h): a registry entry's source
 * opened once, one provider per worker on it, a cell cache per worker that
 * keeps the ray-front's cells between renders, the cells' empty-block masks
 * kept while the tf calls the same value ranges empty, and renders through
 * rf__render_threads (rf_render_threads_cached with those masks). A mutex
 * serialises renders; the cancel flag is an int that the engine reads
 * between cells and rays. The flag is sticky: set by rf_renderer_cancel at
 * any time, cleared only by the render it stops. */
#include <pthread.h>
#include <stdlib.h>
#include <string.h>

#include "provider_calls.h"
#include "worker.h"

struct rf_renderer {
  const rf_provider_entry *e;
  rf_source src;
  int src_open;
  rf_provider **provs;
  rf_cell_cache **caches; /* per worker: cells kept between renders */
  rf_worker_stats *stats;
  int workers;
  uint64_t seed;
  int rendered;           /* a render ran: restart the providers before the next */
  /* the block masks of the workers' sweeps, kept between renders, and the
   * tf's emptiness they were made for (masks.live: there are some) */
  rf__block_share masks;
  rf__tf_empty_sig masks_sig;
  volatile int cancel;
  pthread_mutex_t lock;
};

void rf_renderer_settings_default(rf_renderer_settings *s) {
  if (!s) return;
  memset(s, 0, sizeof *s);
  s->provider = "shm";
  rf_read_hints_default(&s->hints);
  s->cell = RF_DEFAULT_CELL;
  s->workers = 1;
  s->seed = 1;
}

void rf_renderer_close(rf_renderer **rp) {
  if (!rp || !*rp) return;
  rf_renderer *r = *rp;
  for (int w = 0; r->provs && w < r->workers; w++) rf_provider_close(&r->provs[w]);
  for (int w = 0; r->caches && w < r->workers; w++) rf_cell_cache_close(&r->caches[w]);
  free(r->caches);
  rf__block_share_free(&r->masks);
  if (r->src_open) r->e->source_close(&r->src); /* after the providers: they borrow it */
  free(r->provs);
  free(r->stats);
  pthread_mutex_destroy(&r->lock);
  free(r);
  *rp = NULL;
}

static rf_status open_source(rf_renderer *r, const rf_renderer_settings *s, char *eb,
                             size_t el) {
  rf_source_settings ss;
  memset(&ss, 0, sizeof ss);
  ss.volume = s->volume;
  ss.hints = s->hints;
  ss.cell = s->cell;
  ss.cell_given = s->cell_given;
  ss.workers = s->workers;
  ss.seed = s->seed;
  ss.io_threads = s->io_threads;
  ss.resident = s->resident;
  r->src_open = 1;
  return r->e->source_open(&r->src, &ss, eb, el);
}

rf_status rf_renderer_open(rf_renderer **out, const rf_renderer_settings *s, char *eb,
                           size_t el) {
  if (!out) return RF_EINVAL;
  *out = NULL;
  if (!s || s->workers < 1 || s->workers > 4096 || (!s->volume && !s->resident))
    return rf__errf(eb, el, RF_EINVAL, "renderer: need a volume and 1..4096 workers");
  const rf_provider_entry *e = rf_provider_find(s->provider);
  if (!e || !e->methods || !e->source_open)
    return rf__errf(eb, el, RF_EINVAL, "renderer: provider '%s' cannot run in this process",
                    s->provider ? s->provider : "(null)");
  rf_renderer *r = calloc(1, sizeof *r);
  if (!r || pthread_mutex_init(&r->lock, NULL) != 0) {
    free(r);
    return rf__errf(eb, el, RF_ENOMEM, "out of memory");
  }
  r->e = e;
  r->workers = s->workers;
  r->seed = s->seed;
  rf_status st = open_source(r, s, eb, el);
  if (st == RF_OK) {
    r->provs = calloc((size_t)r->workers, sizeof *r->provs);
    r->stats = calloc((size_t)r->workers, sizeof *r->stats);
    r->caches = calloc((size_t)r->workers, sizeof *r->caches);
    if (!r->provs || !r->stats || !r->caches) st = rf__errf(eb, el, RF_ENOMEM, "out of memory");
  }
  for (int w = 0; st == RF_OK && w < r->workers; w++)
    if (rf_cell_cache_open(&r->caches[w]) != RF_OK) st = rf__errf(eb, el, RF_ENOMEM, "out of memory");
  for (int w = 0; st == RF_OK && w < r->workers; w++) {
    st = rf_provider_open(&r->provs[w], e->methods, r->src.configs[w]);
    if (st != RF_OK) rf__errf(eb, el, st, "%s provider %d: %s", e->name, w, rf_strerror(st));
  }
  if (st != RF_OK) {
    rf_renderer_close(&r);
    return st;
  }
  *out = r;
  return RF_OK;
}

const rf_grid *rf_renderer_grid(const rf_renderer *r) { return r ? &r->src.grid : NULL; }
const char *rf_renderer_provider(const rf_renderer *r) { return r ? r->e->name : NULL; }

void rf_renderer_value_range(const rf_renderer *r, double *lo, double *hi) {
  if (!r) return;
  if (lo) *lo = r->src.lo;
  if (hi) *hi = r->src.hi;
}

void rf_renderer_cancel(rf_renderer *r) {
  if (r) __atomic_store_n(&r->cancel, 1, __ATOMIC_RELAXED);
}

void rf_renderer_cancel_clear(rf_renderer *r) {
  if (r) __atomic_store_n(&r->cancel, 0, __ATOMIC_RELAXED);
}

/* The provider's own line for a failed load, else the status. */
static void failure_line(rf_renderer *r, rf_status st, char *eb, size_t el) {
  char line[600];
  if (!eb || !el || eb[0]) return;
  for (int w = 0; w < r->workers; w++) {
    rf_provider_last_error(r->provs[w], line, sizeof line);
    if (line[0]) {
      rf__errf(eb, el, st, "%s", line);
      return;
    }
  }
  rf__errf(eb, el, st, "render failed: %s", rf_strerror(st));
}

/* The kept block masks for a render with tf: those of the renders before if
 * tf calls the same ranges empty as theirs did, else a new, empty table
 * (NULL if none can be had: the render makes its own). */
static rf__block_share *kept_masks(rf_renderer *r, const rf_tf *tf) {
  rf__tf_empty_sig sig;
  rf__tf_empty_sig_of(tf, &sig);
  if (r->masks.live && memcmp(&sig, &r->masks_sig, sizeof sig) == 0) return &r->masks;
  rf__block_share_free(&r->masks);
  if (rf__block_share_init(&r->masks) != RF_OK) return NULL;
  r->masks_sig = sig;
  return &r->masks;
}

rf_status rf_renderer_render(rf_renderer *r, const rf_render_settings *s, rf_image *img,
                             rf_worker_stats *per_worker, char *eb, size_t el) {
  if (eb && el) eb[0] = '\0';
  if (!r || !s || !img) return rf__errf(eb, el, RF_EINVAL, "renderer: missing argument");
  if (s->workers != r->workers || s->seed != r->seed)
    return rf__errf(eb, el, RF_EINVAL,
                    "renderer: settings ask for %d workers and seed %llu; it was opened with "
                    "%d and %llu",
                    s->workers, (unsigned long long)s->seed, r->workers,
                    (unsigned long long)r->seed);
  rf_status st = rf_render_settings_check(s, eb, el);
  if (st != RF_OK) return st;
  pthread_mutex_lock(&r->lock);
  rf_render_settings t = *s;
  /* A cancel is never lost: one made while no render runs (before this one
   * started, or too late to stop the last) cancels this render, which then
   * returns RF_EABORT at once; the render that returns RF_EABORT consumes it. */
  int own = !t.cancel, pre = own && __atomic_load_n(&r->cancel, __ATOMIC_RELAXED);
  if (own) t.cancel = &r->cancel;
  if (pre) {
    st = RF_EABORT;
    memset(r->stats, 0, (size_t)r->workers * sizeof *r->stats);
  }
  for (int w = 0; r->rendered && st == RF_OK && w < r->workers; w++)
    st = rf__prov_restart(r->provs[w]); /* each render's counters are its own */
  rf__block_share *kept = st == RF_OK && t.skip_empty ? kept_masks(r, t.tf) : NULL;
  if (st == RF_OK) st = rf__render_threads(&t, r->provs, r->caches, kept, img, r->stats);
  /* A mask is made whole or not begun (nothing stops block_mask), so even a
   * cancelled render leaves whole ones; after a failure, start afresh. */
  if (kept && st != RF_OK && st != RF_EABORT) rf__block_share_free(&r->masks);
  if (own && st == RF_EABORT) __atomic_store_n(&r->cancel, 0, __ATOMIC_RELAXED);
  if (!pre) r->rendered = 1;
  if (per_worker) memcpy(per_worker, r->stats, (size_t)r->workers * sizeof *r->stats);
  if (st == RF_EABORT) rf__errf(eb, el, st, "render cancelled");
  else if (st != RF_OK) failure_line(r, st, eb, el);
  pthread_mutex_unlock(&r->lock);
  return st;
}

int64_t rf_renderer_cells_held(const rf_renderer *r) {
  int64_t n = 0;
  for (int w = 0; r && w < r->workers; w++) n += rf_cell_cache_cells(r->caches[w]);
  return n;
}
