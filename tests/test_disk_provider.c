/* The disk provider on its own, driven the way the engine drives it:
 * request never blocks, poll and wait hand back completed slots, every slot's
 * floats equal rf_cell_extract's, decompressions, bytes and read calls are
 * counted exactly, no more than C slots are ever held, misuse is refused, and
 * a corrupt cell fails the load with a line naming cell and offset.
 */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <cmocka.h>

#include "store/store_internal.h"
#include "disk/rf_disk.h"
#include "rf_test_util.h"

static char path[600];
static rf_volume *vol;
static rf_store *store;

static rf_provider *open_prov(int threads) {
  rf_disk_config c;
  rf_provider *p = NULL;
  rf_disk_config_default(&c);
  c.store = store;
  c.io_threads = threads;
  assert_int_equal(rf_provider_open(&p, &rf_disk_methods, &c), RF_OK);
  return p;
}

static void describes_the_store(void **state) {
  (void)state;
  rf_provider *p = open_prov(1);
  const rf_provider_methods *m = rf_provider_get_methods(p);
  void *s = rf_provider_state(p);
  rf_grid g;
  assert_string_equal(rf_provider_name(p), "disk");
  assert_int_equal(m->describe(s, &g), RF_OK);
  assert_memory_equal(&g, rf_store_grid(store), sizeof g);
  float *lo = malloc((size_t)g.cells_total * sizeof(float)), *hi = malloc((size_t)g.cells_total * sizeof(float));
  assert_int_equal(m->cell_ranges(s, lo, hi), RF_OK);
  for (int64_t c = 0; c < g.cells_total; c++) {
    float a, b;
    rf_store_cell_range(store, c, &a, &b);
    assert_true(lo[c] == a && hi[c] == b);
    assert_int_equal(m->is_home(s, c), 0);
  }
  free(lo);
  free(hi);
  rf_provider_close(&p);
  assert_null(p);
}

typedef struct driver {
  const rf_provider_methods *m;
  void *s;
  const rf_grid *g;
  int C;
  float **buf;
  int64_t *cell_of;
  float *want;
} driver;

static void check_slot(driver *d, int slot) {
  assert_true(slot >= 0 && slot < d->C && d->cell_of[slot] >= 0);
  assert_int_equal(rf_cell_extract(d->g, RF_DTYPE_INT16, rf_volume_cdata(vol), 0, d->g->dims[2],
                                   d->cell_of[slot], d->want), RF_OK);
  assert_memory_equal(d->want, d->buf[slot], d->g->cell_values * sizeof(float));
  d->m->release(d->s, slot);
  d->cell_of[slot] = -1;
}

/* Load every cell once (in a scrambled order) through C slots. */
static void load_all(driver *d, int use_wait) {
  int64_t n = d->g->cells_total, next = 0, done = 0;
  int slots[64], k;
  while (done < n) {
    for (int i = 0; i < d->C && next < n; i++)
      if (d->cell_of[i] < 0) {
        int64_t c = (next * 7919) % n;
        d->cell_of[i] = c;
        assert_int_equal(d->m->request(d->s, c, i, d->buf[i]), RF_OK);
        next++;
      }
    if (use_wait || next == n) assert_int_equal(d->m->wait(d->s, slots, 64, &k), RF_OK);
    else assert_int_equal(d->m->poll(d->s, slots, 64, &k), RF_OK);
    for (int i = 0; i < k; i++) check_slot(d, slots[i]);
    done += k;
  }
}

static void loads_every_cell_exactly(void **state) {
  (void)state;
  rf_store_info info;
  rf_store_get_info(store, &info);
  for (int threads = 1; threads <= 4; threads++)
    for (int C = 1; C <= 9; C += 4) {
      rf_provider *p = open_prov(threads);
      driver d = {.m = rf_provider_get_methods(p), .s = rf_provider_state(p),
                  .g = rf_store_grid(store), .C = C};
      d.buf = calloc((size_t)C, sizeof *d.buf);
      d.cell_of = malloc((size_t)C * sizeof *d.cell_of);
      d.want = malloc(d.g->cell_values * sizeof(float));
      for (int i = 0; i < C; i++) {
        d.buf[i] = malloc(d.g->cell_values * sizeof(float));
        d.cell_of[i] = -1;
      }
      load_all(&d, C % 2);
      rf_provider_counters ctr;
      rf_disk_provider_stats ps;
      assert_int_equal(d.m->counters(d.s, &ctr), RF_OK);
      assert_int_equal(rf_provider_control(p, RF_PROVIDER_CTL_BACKEND_STATS, &ps), RF_OK);
      assert_int_equal(ctr.decompressions, (uint64_t)d.g->cells_total);
      assert_int_equal(ctr.bytes_read, info.compressed_bytes);
      assert_int_equal(ctr.read_calls, (uint64_t)d.g->cells_total); /* one pread per frame */
      assert_true(ps.peak_slots <= C);
      assert_true(ps.peak_decoding <= (C < threads ? C : threads));
      /* Beyond the engine's slots: per thread one frame, one native cell, a DCtx. */
      assert_true(ctr.extra_bytes >= ps.scratch_bytes);
      assert_true(ps.scratch_bytes <= (uint64_t)threads * (info.max_frame_bytes +
                                      rf__store_raw_bytes(store) + (1u << 20)));
      int k;
      assert_int_equal(d.m->wait(d.s, (int[4]){0}, 4, &k), RF_EPROVIDER); /* none in flight */
      for (int i = 0; i < C; i++) free(d.buf[i]);
      free(d.buf);
      free(d.cell_of);
      free(d.want);
      rf_provider_close(&p);
    }
}

static void refuses_misuse(void **state) {
  (void)state;
  rf_disk_config c;
  rf_provider *p = NULL;
  rf_disk_config_default(&c);
  assert_int_equal(rf_provider_open(&p, &rf_disk_methods, &c), RF_EINVAL); /* no store */
  c.store = store;
  c.io_threads = 0;
  assert_int_equal(rf_provider_open(&p, &rf_disk_methods, &c), RF_EINVAL);
  c.io_threads = 65;
  assert_int_equal(rf_provider_open(&p, &rf_disk_methods, &c), RF_EINVAL);
  assert_null(p);
  p = open_prov(2);
  const rf_provider_methods *m = rf_provider_get_methods(p);
  void *s = rf_provider_state(p);
  float *b = malloc(rf_store_grid(store)->cell_values * sizeof(float));
  const float *home;
  assert_int_equal(m->request(s, -1, 0, b), RF_EINVAL);
  assert_int_equal(m->request(s, rf_store_grid(store)->cells_total, 0, b), RF_EINVAL);
  assert_int_equal(m->request(s, 0, 0, NULL), RF_EINVAL);
  assert_int_equal(m->home_cell(s, 0, &home), RF_EINVAL); /* no cell is home here, as every back-end says */
  assert_int_equal(m->request(s, 0, 3, b), RF_OK);
  assert_int_equal(m->request(s, 1, 3, b), RF_EPROVIDER); /* slot 3 still in flight */
  int k, slot;
  assert_int_equal(m->wait(s, &slot, 1, &k), RF_OK);
  assert_int_equal(k, 1);
  assert_int_equal(slot, 3);
  /* Re-requesting a delivered slot without release is a release. */
  assert_int_equal(m->request(s, 1, 3, b), RF_OK);
  assert_int_equal(m->wait(s, &slot, 1, &k), RF_OK);
  rf_disk_provider_stats ps;
  assert_int_equal(rf_provider_control(p, RF_PROVIDER_CTL_BACKEND_STATS, &ps), RF_OK);
  assert_int_equal(ps.peak_slots, 1);
  free(b);
  rf_provider_close(&p);
}

static void corrupt_cell_fails_the_load(void **state) {
  (void)state;
  char bad[640], err[512];
  size_t n;
  snprintf(bad, sizeof bad, "%s/bad.rfb", rft_dir);
  uint8_t *bytes = rft_read_file(path, &n);
  const rf__store_entry *e = rf__store_entry_at(store, 11);
  bytes[e->offset + e->csize / 2] ^= 0x10;
  assert_int_equal(rft_write_file(bad, bytes, n), 0);
  free(bytes);
  rf_store *d = NULL;
  assert_int_equal(rf_store_open(&d, bad, NULL, NULL, 0), RF_OK);
  rf_disk_config c;
  rf_provider *p = NULL;
  rf_disk_config_default(&c);
  c.store = d;
  c.io_threads = 3;
  c.drop_after_read = 1;
  assert_int_equal(rf_provider_open(&p, &rf_disk_methods, &c), RF_OK);
  const rf_provider_methods *m = rf_provider_get_methods(p);
  void *s = rf_provider_state(p);
  int64_t total = rf_store_grid(d)->cells_total;
  float *buf = malloc((size_t)total * rf_store_grid(d)->cell_values * sizeof(float));
  rf_status st = RF_OK;
  for (int64_t cl = 0; cl < total && st == RF_OK; cl++)
    st = m->request(s, cl, (int)cl, buf + (size_t)cl * rf_store_grid(d)->cell_values);
  int slots[64], k, got = 0;
  while (st == RF_OK && got < total) {
    st = m->wait(s, slots, 64, &k);
    got += k;
  }
  assert_int_equal(st, RF_ECORRUPT);
  rf_store_last_error(d, err, sizeof err);
  char want[64];
  snprintf(want, sizeof want, "cell 11 (offset %llu", (unsigned long long)e->offset);
  assert_non_null(strstr(err, want));
  assert_int_equal(m->poll(s, slots, 64, &k), RF_ECORRUPT); /* sticky */
  rf_provider_close(&p);
  free(buf);
  rf_store_close(&d);
}

static int setup(void **state) {
  (void)state;
  if (rft_scratch_open("prov") != 0) return -1;
  snprintf(path, sizeof path, "%s/p.rfb", rft_dir);
  vol = rft_volume(30, 27, 22, RF_DTYPE_INT16, 1); /* 5 x 5 x 4 cells of 6 */
  if (rft_store(path, vol, 6, 2) != RF_OK) return -1;
  return rf_store_open(&store, path, NULL, NULL, 0) == RF_OK ? 0 : -1;
}

static int teardown(void **state) {
  (void)state;
  rf_store_close(&store);
  rf_volume_close(&vol);
  rft_scratch_close();
  return 0;
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(describes_the_store),
      cmocka_unit_test(loads_every_cell_exactly),
      cmocka_unit_test(refuses_misuse),
      cmocka_unit_test(corrupt_cell_fails_the_load),
  };
  return cmocka_run_group_tests(tests, setup, teardown);
}
