/* rf-render --provider=disk: open the brick store once, give every worker
 * thread its own disk provider on it (its own I/O threads, --io-threads),
 * render with rf_render_threads, then hand the image and counters to
 * output.c. The store's cell edge is fixed when it is built; --cell, if
 * given, must agree. Nothing but the cache, the I/O threads'
 * scratch, the index, the rays and the image is held in memory.
 */
#include <stdlib.h>

#include "disk/rf_disk.h"
#include "output.h"

typedef struct disk_run {
  rf_store *store;
  rf_disk_config *cfg;
  rf_provider **provs;
  rf_worker_stats *stats;
  rf_image *img;
  rf_tf *tf;
  int workers;
} disk_run;

static void run_free(disk_run *r) {
  for (int w = 0; r->provs && w < r->workers; w++) rf_provider_close(&r->provs[w]);
  free(r->provs);
  free(r->cfg);
  free(r->stats);
  rf_image_close(&r->img);
  rf_tf_close(&r->tf);
  rf_store_close(&r->store); /* after the providers: they borrow it */
}

/* Open the store; the tf's default range is the index's value range. */
static int load(disk_run *r, const rf_render_opts *o) {
  char e[1024] = "";
  rf_store_info in;
  rf_status st = rf_store_open(&r->store, o->volume, NULL, e, sizeof e);
  if (st != RF_OK) return rf_out_fail("%s", e[0] ? e : rf_strerror(st));
  rf_store_get_info(r->store, &in);
  if (o->cell_given && o->cell != in.cell)
    return rf_out_fail("%s: the store's cells are %d voxels, not --cell=%d (rebuild with "
                       "rf-brick build --cell=%d)", o->volume, in.cell, o->cell, o->cell);
  if (o->drop_cache && rf_store_drop_cache(r->store) != RF_OK)
    return rf_out_fail("%s: cannot drop the store from the page cache", o->volume);
  return rf_out_tf(o, in.value_lo, in.value_hi, &r->tf);
}

static int open_providers(disk_run *r, const rf_render_opts *o) {
  r->cfg = calloc((size_t)r->workers, sizeof *r->cfg);
  r->provs = calloc((size_t)r->workers, sizeof *r->provs);
  r->stats = calloc((size_t)r->workers, sizeof *r->stats);
  if (!r->cfg || !r->provs || !r->stats) return rf_out_fail("out of memory");
  for (int w = 0; w < r->workers; w++) {
    rf_disk_config_default(&r->cfg[w]);
    r->cfg[w].store = r->store;
    if (o->io_threads > 0) r->cfg[w].io_threads = o->io_threads > 64 ? 64 : o->io_threads;
    rf_status st = rf_provider_open(&r->provs[w], &rf_disk_methods, &r->cfg[w]);
    if (st != RF_OK) return rf_out_fail("disk provider %d: %s", w, rf_strerror(st));
  }
  return 0;
}

/* A failed load names its cell and offset through the store's note. */
static int render_failed(disk_run *r, rf_status st) {
  char line[600];
  rf_store_last_error(r->store, line, sizeof line);
  if (line[0]) return rf_out_fail("%s", line);
  return rf_out_fail("render failed: %s", rf_strerror(st));
}

static int render(disk_run *r, const rf_render_opts *o, rf_render_settings *s) {
  rf_status st = RF_OK;
  int rc = rf_out_render_threads(o, s, r->tf, r->provs, r->workers, &r->img, r->stats, &st);
  return rc < 0 ? render_failed(r, st) : rc;
}

int rf_tool_run_disk(const rf_render_opts *o) {
  double t0 = rf_out_now();
  rf_render_settings s = o->settings;
  rf_run_info run;
  disk_run r = {0};
  r.workers = s.workers;
  int rc = load(&r, o);
  if (rc == 0) rc = open_providers(&r, o);
  if (rc == 0) rc = render(&r, o, &s);
  if (rc == 0) {
    rf_out_run_info(&run, o, rf_store_grid(r.store));
    rc = rf_out_results(o, r.img, &run, r.stats, r.workers, t0);
  }
  run_free(&r);
  return rc;
}
