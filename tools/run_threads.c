/* rf-render with a back-end whose workers are threads of this process (shm,
 * disk, and any other the registry lists with a source): open the volume
 * through the entry's source, one provider per worker on it, render with
 * rf_render_threads, then hand the image and counters to output.c. Nothing
 * here names a back-end: what differs between them is in their entries.
 *
 * render_s comes from the engine (the sweep alone: reading and bricking are
 * excluded); wall_s is the whole run, from before the volume is read.
 */
#include <stdlib.h>

#include "levels.h"
#include "output.h"

typedef struct thread_run {
  const rf_provider_entry *e;
  rf_source src;
  int src_open;
  rf_provider **provs;
  rf_worker_stats *stats;
  rf_image *img;
  rf_tf *tf;
  int workers;
} thread_run;

static void run_free(thread_run *r) {
  for (int w = 0; r->provs && w < r->workers; w++) rf_provider_close(&r->provs[w]);
  free(r->provs);
  free(r->stats);
  rf_image_close(&r->img);
  rf_tf_close(&r->tf);
  if (r->src_open) r->e->source_close(&r->src); /* after the providers: they borrow it */
}

static int load(thread_run *r, const rf_render_opts *o) {
  char e[1024] = "";
  rf_source_settings ss = {0};
  ss.volume = o->volume;
  ss.hints = o->hints;
  ss.cell = o->cell;
  ss.cell_given = o->cell_given;
  ss.workers = r->workers;
  ss.seed = o->settings.seed;
  ss.io_threads = o->io_threads;
  r->src_open = 1;
  rf_status st = r->e->source_open(&r->src, &ss, e, sizeof e);
  if (st != RF_OK) return rf_out_fail("%s", e[0] ? e : rf_strerror(st));
  return 0;
}

static int open_providers(thread_run *r, const rf_render_opts *o) {
  r->provs = calloc((size_t)r->workers, sizeof *r->provs);
  r->stats = calloc((size_t)r->workers, sizeof *r->stats);
  if (!r->provs || !r->stats) return rf_out_fail("out of memory");
  for (int w = 0; w < r->workers; w++) {
    rf_status st = rf_provider_open(&r->provs[w], r->e->methods, r->src.configs[w]);
    if (st != RF_OK) return rf_out_fail("%s provider %d: %s", r->e->name, w, rf_strerror(st));
  }
  /* --drop-cache: only back-ends with files to drop know the operation. */
  if (o->drop_cache) {
    rf_status st = rf_provider_control(r->provs[0], RF_PROVIDER_CTL_DROP_PAGE_CACHE, NULL);
    if (st != RF_OK && st != RF_ENOTSUP)
      return rf_out_fail("%s: cannot drop the store from the page cache", o->volume);
  }
  return rf_out_tf(o, &r->src.grid, r->src.lo, r->src.hi, &r->tf);
}

/* A failed load names its cell and offset through the provider's last error. */
static int render_failed(thread_run *r, rf_status st) {
  char line[600];
  for (int w = 0; w < r->workers; w++) {
    rf_provider_last_error(r->provs[w], line, sizeof line);
    if (line[0]) return rf_out_fail("%s", line);
  }
  return rf_out_fail("render failed: %s", rf_strerror(st));
}

static int render(thread_run *r, const rf_render_opts *o, rf_render_settings *s) {
  rf_status st = RF_OK;
  int rc = rf_out_render_threads(o, s, r->tf, r->provs, r->workers, &r->img, r->stats, &st);
  return rc < 0 ? render_failed(r, st) : rc;
}

int rf_tool_run_threads(const rf_render_opts *given, const rf_provider_entry *e) {
  double t0 = rf_out_now();
  rf_render_opts opts = *given; /* the default step follows the level loaded */
  const rf_render_opts *o = &opts;
  rf_render_settings s = o->settings;
  rf_run_info run;
  thread_run r = {0};
  r.e = e;
  r.workers = s.workers;
  int rc = load(&r, o);
  if (rc == 0) rf_tool_default_step(&opts, &r.src.grid), s.step = opts.settings.step;
  if (rc == 0) { /* the light's level follows the volume's size */
    rf_tool_shadow_levels(&opts, &r.src.grid);
    s.shadow_res = opts.settings.shadow_res;
    s.shadow_level = opts.settings.shadow_level;
  }
  if (rc == 0)
    rc = rf_out_plan_memory(o, &s, &r.src.grid, r.workers, o->output != NULL,
                            o->memory ? o->memory : rf_out_default_memory());
  if (rc == 0) rc = open_providers(&r, o);
  if (rc == 0) rc = render(&r, o, &s);
  if (rc == 0) {
    rf_out_run_info(&run, o, &r.src.grid);
    rc = rf_out_results(o, r.img, &run, r.stats, r.workers, t0, 1);
  }
  run_free(&r);
  return rc;
}
