/* Stats: adding worker counters, and the JSON file parsed back with jansson:
 * every key of docs/design.md, "Counters", present, in order, with the right totals
 * (sums; phases, render_s, stall_s and first_phase_s maxima; peak_cache_bytes
 * summed). */
#include <dirent.h>
#include <math.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include <cmocka.h>

#define RFT_TAG "test-stats"
#include "rf_test_util.h"
#include <jansson.h>

#include "rayfront/stats.h"

static const char *const top_keys[] = {
    "provider",   "traversal",    "workers",        "frames",         "phases",
    "cache_cells", "cell",        "cells_total",    "level",          "width",          "height",
    "rays",       "samples",      "cells_needed",   "fetches",        "refetches",
    "wasted_fetches", "cache_hits", "decompressions", "bytes_read",   "read_calls",
    "messages",   "bytes_sent",   "wall_s",         "render_s",       "stall_s",
    "first_phase_s",
    "peak_cache_bytes", "peak_cache_bytes_max", "samples_per_s", "skipped_cells",
    "block_masks", "per_worker"};

static const char *const counter_keys[] = {
    "rays",       "samples",  "cells_needed",   "fetches",    "refetches", "wasted_fetches",
    "cache_hits", "decompressions", "bytes_read", "read_calls", "messages", "bytes_sent",
    "phases",     "skipped_cells", "block_masks", "peak_cache_bytes"};

static uint64_t counter(const rf_worker_stats *s, const char *key) {
  const struct {
    const char *k;
    size_t off;
  } map[] = {
#define F(x) {#x, offsetof(rf_worker_stats, x)}
      F(rays),       F(samples),        F(cells_needed), F(fetches),    F(refetches),
      F(wasted_fetches), F(cache_hits), F(decompressions), F(bytes_read), F(read_calls),
      F(messages),   F(bytes_sent),     F(phases),       F(skipped_cells), F(block_masks),
      F(peak_cache_bytes),
#undef F
  };
  for (size_t i = 0; i < sizeof map / sizeof map[0]; i++)
    if (strcmp(map[i].k, key) == 0) return *(const uint64_t *)((const char *)s + map[i].off);
  fail_msg("no counter %s", key);
  return 0;
}

static void fill(rf_worker_stats *s, int w) {
  memset(s, 0, sizeof *s);
  uint64_t b = (uint64_t)(w + 1);
  s->rays = 1000 * b;
  s->samples = 100000 * b;
  s->cells_needed = 10 * b;
  s->refetches = b;
  s->wasted_fetches = 2 * b;
  s->fetches = s->cells_needed + s->refetches + s->wasted_fetches;
  s->cache_hits = 7 * b;
  s->decompressions = 3 * b;
  s->bytes_read = 4096 * b;
  s->read_calls = 5 * b;
  s->messages = 11 * b;
  s->bytes_sent = 8192 * b;
  s->phases = w == 1 ? 4 : 3;
  s->skipped_cells = 13 * b;
  s->block_masks = 17 * b;
  s->render_s = w == 1 ? 2.5 : 1.0 + 0.1 * w;
  s->stall_s = w == 2 ? 0.75 : 0.25;
  s->first_phase_s = w == 1 ? 0.5 : 0.125;
  s->peak_cache_bytes = 1000 * b;
}

static void test_add(void **state) {
  (void)state;
  rf_worker_stats a, b;
  fill(&a, 0);
  fill(&b, 1);
  rf_worker_stats_add(&a, &b);
  assert_int_equal(a.rays, 3000);
  assert_int_equal(a.samples, 300000);
  assert_int_equal(a.fetches, 39);
  assert_int_equal(a.bytes_sent, 3 * 8192);
  assert_int_equal(a.phases, 7);
  assert_int_equal(a.skipped_cells, 39);
  assert_int_equal(a.block_masks, 51);
  assert_true(a.render_s == 2.5);
  assert_true(a.stall_s == 0.25);
  assert_true(a.first_phase_s == 0.5);
  assert_int_equal(a.peak_cache_bytes, 2000);
}

static json_t *load(const char *path) {
  json_error_t err;
  json_t *j = json_load_file(path, 0, &err);
  if (!j) fail_msg("%s:%d: %s", path, err.line, err.text);
  return j;
}

static void check_run(json_t *j, const rf_worker_stats *pw, int n) {
  assert_string_equal(json_string_value(json_object_get(j, "provider")), "shm");
  assert_string_equal(json_string_value(json_object_get(j, "traversal")), "rayfront");
  assert_int_equal(json_integer_value(json_object_get(j, "workers")), n);
  assert_int_equal(json_integer_value(json_object_get(j, "frames")), 30);
  assert_int_equal(json_integer_value(json_object_get(j, "cache_cells")), 64);
  assert_int_equal(json_integer_value(json_object_get(j, "cell")), 8);
  assert_int_equal(json_integer_value(json_object_get(j, "cells_total")), 4096);
  assert_int_equal(json_integer_value(json_object_get(j, "width")), 256);
  assert_int_equal(json_integer_value(json_object_get(j, "height")), 128);
  assert_float_equal(json_real_value(json_object_get(j, "wall_s")), 3.5, 0);
  assert_int_equal(json_integer_value(json_object_get(j, "phases")), 4);
  for (size_t k = 0; k < sizeof counter_keys / sizeof counter_keys[0]; k++) {
    const char *key = counter_keys[k];
    if (!strcmp(key, "phases") || !strcmp(key, "peak_cache_bytes")) continue;
    uint64_t sum = 0;
    for (int w = 0; w < n; w++) sum += counter(&pw[w], key);
    json_t *v = json_object_get(j, key);
    assert_true(json_is_integer(v));
    if ((uint64_t)json_integer_value(v) != sum) fail_msg("%s: %lld != %llu", key,
                                                         json_integer_value(v), (unsigned long long)sum);
  }
  assert_int_equal(json_integer_value(json_object_get(j, "peak_cache_bytes")), 6000);
  assert_int_equal(json_integer_value(json_object_get(j, "peak_cache_bytes_max")), 3000);
  assert_float_equal(json_real_value(json_object_get(j, "render_s")), 2.5, 0);
  assert_float_equal(json_real_value(json_object_get(j, "stall_s")), 0.75, 0);
  assert_float_equal(json_real_value(json_object_get(j, "first_phase_s")), 0.5, 0);
  assert_float_equal(json_real_value(json_object_get(j, "samples_per_s")), 600000 / 2.5, 1e-6);
  assert_int_equal(json_integer_value(json_object_get(j, "fetches")),
                   json_integer_value(json_object_get(j, "cells_needed")) +
                       json_integer_value(json_object_get(j, "wasted_fetches")) +
                       json_integer_value(json_object_get(j, "refetches")));
}

static void check_workers(json_t *arr, const rf_worker_stats *pw, int n) {
  assert_true(json_is_array(arr));
  assert_int_equal(json_array_size(arr), n);
  for (int w = 0; w < n; w++) {
    json_t *o = json_array_get(arr, (size_t)w);
    assert_int_equal(json_integer_value(json_object_get(o, "worker")), w);
    for (size_t k = 0; k < sizeof counter_keys / sizeof counter_keys[0]; k++) {
      json_t *v = json_object_get(o, counter_keys[k]);
      assert_true(json_is_integer(v));
      assert_int_equal(json_integer_value(v), counter(&pw[w], counter_keys[k]));
    }
    assert_float_equal(json_real_value(json_object_get(o, "render_s")), pw[w].render_s, 0);
    assert_float_equal(json_real_value(json_object_get(o, "stall_s")), pw[w].stall_s, 0);
    assert_float_equal(json_real_value(json_object_get(o, "first_phase_s")), pw[w].first_phase_s,
                       0);
    assert_float_equal(json_real_value(json_object_get(o, "samples_per_s")),
                       (double)pw[w].samples / pw[w].render_s, 1e-6);
  }
}

static void test_write(void **state) {
  (void)state;
  enum { NW = 3 };
  rf_worker_stats pw[NW];
  for (int w = 0; w < NW; w++) fill(&pw[w], w);
  rf_run_info run = {"shm", "rayfront", NW, 30, 64, 8, 4096, 256, 128, 3.5, 0, 0, 0};
  char path[600], e[256] = "";
  snprintf(path, sizeof path, "%s/s.json", rft_dir);
  assert_int_equal(rf_stats_write_json(path, &run, pw, NW, e, sizeof e), RF_OK);
  json_t *j = load(path);
  assert_true(json_is_object(j));
  /* Exactly the documented keys, in the documented order. */
  assert_int_equal(json_object_size(j), sizeof top_keys / sizeof top_keys[0]);
  size_t i = 0;
  const char *key;
  json_t *val;
  json_object_foreach(j, key, val) {
    (void)val;
    assert_string_equal(key, top_keys[i]);
    i++;
  }
  check_run(j, pw, NW);
  check_workers(json_object_get(j, "per_worker"), pw, NW);
  json_decref(j);
  unlink(path);
}

static void test_edge_values(void **state) {
  (void)state;
  rf_worker_stats pw[1];
  memset(pw, 0, sizeof pw);
  pw[0].render_s = NAN;
  rf_run_info run = {"disk", NULL, 1, 1, 1, 16, 1, 1, 1, 0, 0, 0, 0};
  char path[600];
  snprintf(path, sizeof path, "%s/s.json", rft_dir);
  assert_int_equal(rf_stats_write_json(path, &run, pw, 1, NULL, 0), RF_OK);
  json_t *j = load(path);
  assert_true(json_is_null(json_object_get(j, "render_s")));
  assert_true(json_is_null(json_object_get(j, "traversal")));
  assert_float_equal(json_real_value(json_object_get(j, "samples_per_s")), 0, 0);
  json_decref(j);
  /* No workers: an empty per_worker array, zero totals. */
  assert_int_equal(rf_stats_write_json(path, &run, NULL, 0, NULL, 0), RF_OK);
  j = load(path);
  assert_int_equal(json_array_size(json_object_get(j, "per_worker")), 0);
  assert_int_equal(json_integer_value(json_object_get(j, "fetches")), 0);
  json_decref(j);
  unlink(path);
}

static void test_write_fail(void **state) {
  (void)state;
  rf_worker_stats pw[1];
  memset(pw, 0, sizeof pw);
  rf_run_info run = {"shm", "rayfront", 1, 1, 1, 16, 1, 1, 1, 0, 0, 0, 0};
  char path[600], e[256] = "";
  snprintf(path, sizeof path, "%s/missing/s.json", rft_dir);
  assert_int_equal(rf_stats_write_json(path, &run, pw, 1, e, sizeof e), RF_EWRITE);
  assert_non_null(strstr(e, "missing/s.json"));
  assert_int_equal(rft_count_files(rft_dir), 0);
  assert_int_equal(rf_stats_write_json(NULL, &run, pw, 1, NULL, 0), RF_EINVAL);
  assert_int_equal(rf_stats_write_json(path, NULL, pw, 1, NULL, 0), RF_EINVAL);
  assert_int_equal(rf_stats_write_json(path, &run, NULL, 1, NULL, 0), RF_EINVAL);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_add),
      cmocka_unit_test(test_write),
      cmocka_unit_test(test_edge_values),
      cmocka_unit_test(test_write_fail),
  };
  return cmocka_run_group_tests(tests, rft_setup, rft_teardown_empty);
}
