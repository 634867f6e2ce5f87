/* Run statistics: adding per-worker counters, and the stats JSON of
 * docs/design.md, "Counters" (rf-render --stats), written with jansson, crash-safe.
 *
 * Totals at the top level: counters are sums over workers; phases, render_s,
 * stall_s and first_phase_s are the maximum over workers (workers run
 * concurrently, so the slowest one is the run's time); peak_cache_bytes is
 * the sum (the memory the whole run held) and peak_cache_bytes_max the
 * largest single worker's.
 */
#include <errno.h>
#include <math.h>
#include <stddef.h>
#include <stdlib.h>
#include <string.h>

#include <jansson.h>

#include "rf_internal.h"

static double max_d(double a, double b) { return a > b ? a : b; }
static uint64_t max_u(uint64_t a, uint64_t b) { return a > b ? a : b; }

/* The counters common to the totals and each worker, summed by
 * rf_worker_stats_add and written in this order. */
#define COUNTER(f) {#f, offsetof(rf_worker_stats, f)}
static const struct counter {
  const char *key;
  size_t off;
} counters[] = {
    COUNTER(rays),       COUNTER(samples),        COUNTER(cells_needed),
    COUNTER(fetches),    COUNTER(refetches),      COUNTER(wasted_fetches),
    COUNTER(cache_hits), COUNTER(decompressions), COUNTER(bytes_read),
    COUNTER(read_calls), COUNTER(messages),       COUNTER(bytes_sent),
};
#undef COUNTER
#define NCOUNTERS (sizeof counters / sizeof counters[0])

static uint64_t counter_of(const rf_worker_stats *s, size_t i) {
  uint64_t v;
  memcpy(&v, (const char *)s + counters[i].off, sizeof v);
  return v;
}

void rf_worker_stats_add(rf_worker_stats *a, const rf_worker_stats *b) {
  for (size_t i = 0; i < NCOUNTERS; i++) {
    uint64_t sum = counter_of(a, i) + counter_of(b, i);
    memcpy((char *)a + counters[i].off, &sum, sizeof sum);
  }
  a->phases += b->phases;
  a->skipped_cells += b->skipped_cells;
  a->block_masks += b->block_masks;
  a->render_s = max_d(a->render_s, b->render_s);
  a->stall_s = max_d(a->stall_s, b->stall_s);
  a->first_phase_s = max_d(a->first_phase_s, b->first_phase_s);
  a->peak_cache_bytes = max_u(a->peak_cache_bytes, b->peak_cache_bytes);
  a->light_rays += b->light_rays;
  a->light_samples += b->light_samples;
  a->light_cells_needed += b->light_cells_needed;
  a->light_fetches += b->light_fetches;
  a->light_refetches += b->light_refetches;
  a->light_s = max_d(a->light_s, b->light_s);
}

/* The light sweep's own counters, as an object "light" (shadows only). */
static void put_light(json_t *o, const rf_worker_stats *s, int *bad);

/* ---- building the document; each setter records a failure in *bad ---- */

static void set_new(json_t *o, const char *key, json_t *v, int *bad) {
  if (!v || json_object_set_new(o, key, v) != 0) *bad = 1;
}

static void set_u64(json_t *o, const char *key, uint64_t v, int *bad) {
  /* json_int_t is signed 64-bit; no honest counter reaches 2^63. */
  set_new(o, key, json_integer(v > (uint64_t)INT64_MAX ? INT64_MAX : (json_int_t)v), bad);
}

static void set_real(json_t *o, const char *key, double v, int *bad) {
  set_new(o, key, isfinite(v) ? json_real(v) : json_null(), bad);
}

static void set_str(json_t *o, const char *key, const char *v, int *bad) {
  set_new(o, key, v ? json_string(v) : json_null(), bad);
}

/* The counters common to the totals and each worker, in the order of
 * docs/design.md, "Counters". */
static void put_counters(json_t *o, const rf_worker_stats *s, int *bad) {
  for (size_t i = 0; i < NCOUNTERS; i++) set_u64(o, counters[i].key, counter_of(s, i), bad);
}

static void put_times(json_t *o, const rf_worker_stats *s, int *bad) {
  set_real(o, "render_s", s->render_s, bad);
  set_real(o, "stall_s", s->stall_s, bad);
  set_real(o, "first_phase_s", s->first_phase_s, bad);
  set_u64(o, "peak_cache_bytes", s->peak_cache_bytes, bad);
}

static void put_light(json_t *o, const rf_worker_stats *s, int *bad) {
  if (!s->light_rays) return;
  json_t *l = json_object();
  if (!l) {
    *bad = 1;
    return;
  }
  set_u64(l, "rays", s->light_rays, bad);
  set_u64(l, "samples", s->light_samples, bad);
  set_u64(l, "cells_needed", s->light_cells_needed, bad);
  set_u64(l, "fetches", s->light_fetches, bad);
  set_u64(l, "refetches", s->light_refetches, bad);
  set_real(l, "light_s", s->light_s, bad);
  set_new(o, "light", l, bad);
}

static double per_second(uint64_t n, double s) { return s > 0 ? (double)n / s : 0.0; }

static json_t *worker_json(const rf_worker_stats *s, int w, int *bad) {
  json_t *o = json_object();
  if (!o) {
    *bad = 1;
    return NULL;
  }
  set_u64(o, "worker", (uint64_t)w, bad);
  set_u64(o, "phases", s->phases, bad);
  put_counters(o, s, bad);
  put_times(o, s, bad);
  set_real(o, "samples_per_s", per_second(s->samples, s->render_s), bad);
  set_u64(o, "skipped_cells", s->skipped_cells, bad);
  set_u64(o, "block_masks", s->block_masks, bad);
  put_light(o, s, bad);
  return o;
}

/* Totals: sums by rf_worker_stats_add (which maximises times and peaks),
 * then phases as the maximum and peak_cache_bytes as the sum. */
static void totals(const rf_worker_stats *pw, int workers, rf_worker_stats *t,
                   uint64_t *peak_max) {
  uint64_t phases = 0, peak_sum = 0;
  memset(t, 0, sizeof *t);
  for (int w = 0; w < workers; w++) {
    rf_worker_stats_add(t, &pw[w]);
    phases = max_u(phases, pw[w].phases);
    peak_sum += pw[w].peak_cache_bytes;
  }
  *peak_max = t->peak_cache_bytes;
  t->phases = phases;
  t->peak_cache_bytes = peak_sum;
}

static json_t *run_json(const rf_run_info *run, const rf_worker_stats *pw, int workers,
                        int *bad) {
  rf_worker_stats t;
  uint64_t peak_max;
  json_t *o = json_object(), *arr = json_array();
  totals(pw, workers, &t, &peak_max);
  if (!o || !arr) {
    *bad = 1;
    json_decref(o);
    json_decref(arr);
    return NULL;
  }
  set_str(o, "provider", run->provider, bad);
  set_str(o, "traversal", run->traversal, bad);
  set_u64(o, "workers", (uint64_t)workers, bad);
  set_u64(o, "frames", (uint64_t)run->frames, bad);
  set_u64(o, "phases", t.phases, bad);
  set_u64(o, "cache_cells", (uint64_t)run->cache_cells, bad);
  set_u64(o, "cell", (uint64_t)run->cell, bad);
  set_u64(o, "cells_total", (uint64_t)run->cells_total, bad);
  set_u64(o, "level", (uint64_t)(run->level > 0 ? run->level : 0), bad);
  set_u64(o, "width", (uint64_t)run->width, bad);
  set_u64(o, "height", (uint64_t)run->height, bad);
  put_counters(o, &t, bad);
  set_real(o, "wall_s", run->wall_s, bad);
  put_times(o, &t, bad);
  set_u64(o, "peak_cache_bytes_max", peak_max, bad);
  set_real(o, "samples_per_s", per_second(t.samples, t.render_s), bad);
  set_u64(o, "skipped_cells", t.skipped_cells, bad);
  set_u64(o, "block_masks", t.block_masks, bad);
  put_light(o, &t, bad);
  json_t *light = json_object_get(o, "light");
  if (light) {
    set_u64(light, "shadow_res", (uint64_t)(run->shadow_res > 0 ? run->shadow_res : 0), bad);
    set_u64(light, "level", (uint64_t)(run->shadow_level > 0 ? run->shadow_level : 0), bad);
  }
  for (int w = 0; w < workers; w++)
    if (json_array_append_new(arr, worker_json(&pw[w], w, bad)) != 0) *bad = 1;
  set_new(o, "per_worker", arr, bad);
  return o;
}

/* The document is rendered to memory first, into a buffer of the size a
 * counting pass gave: json_dumps grows a buffer of its own, and jansson 2.14
 * ignores a failure to grow it while writing an object key (the key is
 * silently dropped and the call succeeds: found by tests/test_faults_output.c).
 * A fixed buffer never fails, so the two passes agree unless jansson's own
 * bookkeeping ran out of memory, which it reports. Then one fwrite. */
static char *dump_text(const json_t *doc, size_t *len) {
  const size_t flags = JSON_INDENT(2) | JSON_PRESERVE_ORDER;
  size_t n = json_dumpb(doc, NULL, 0, flags);
  char *text = n ? rf__malloc(n) : NULL;
  if (text && json_dumpb(doc, text, n, flags) != n) {
    free(text);
    text = NULL;
  }
  *len = n;
  return text;
}

typedef struct text_job {
  const char *text, *path;
  size_t n;
} text_job;

/* The text and a newline (an rf__put_fn). */
static rf_status put_text(FILE *f, void *ctx, char *errbuf, size_t errlen) {
  const text_job *j = ctx;
  if (fwrite(j->text, 1, j->n, f) != j->n || fputc('\n', f) == EOF)
    return rf__errf(errbuf, errlen, RF_EWRITE, "%s: cannot write: %s", j->path, strerror(errno));
  return RF_OK;
}

static rf_status dump_atomic(const char *path, const json_t *doc, char *errbuf, size_t errlen) {
  size_t n = 0;
  char *text = dump_text(doc, &n);
  rf_status st;
  if (!text) return rf__errf(errbuf, errlen, RF_ENOMEM, "%s: out of memory", path);
  text_job job = {text, path, n};
  st = rf__write_atomic(path, put_text, &job, errbuf, errlen);
  free(text);
  return st;
}

rf_status rf_stats_write_json(const char *path, const rf_run_info *run,
                              const rf_worker_stats *per_worker, int workers, char *errbuf,
                              size_t errlen) {
  int bad = 0;
  if (!path || !*path || !run || workers < 0 || (workers > 0 && !per_worker))
    return rf__errf(errbuf, errlen, RF_EINVAL, "stats output: bad arguments");
  json_t *doc = run_json(run, per_worker, workers, &bad);
  rf_status st = RF_OK;
  if (!doc || bad) st = rf__errf(errbuf, errlen, RF_ENOMEM, "%s: out of memory", path);
  else st = dump_atomic(path, doc, errbuf, errlen);
  json_decref(doc);
  return st;
}
