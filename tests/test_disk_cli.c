/* The disk tools end to end (built binaries from RF_TOOLS_DIR): rf-gen
 * streams a data set into a store, rf-brick builds the same store from the
 * NRRD, info and verify report on it, rf-render --provider=disk writes the
 * same PNG bytes as --provider=shm for every traversal; and every bad store
 * (missing, empty, truncated, wrong magic, corrupt cell) gives one line on
 * stderr and exit 1 from rf-brick and rf-render alike.
 */
#include <fcntl.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <sys/wait.h>
#include <cmocka.h>

#define RFT_TAG "disk-cli"

#include "store/store_internal.h"
#include "disk/rf_disk.h"
#include "rf_test_util.h"

/* Run tool (in RF_TOOLS_DIR) with space-separated args; "D/" is the dir. */
static void run(const char *tool, const char *args, rft_outcome *r) {
  rft_exec(rft_tool(tool), args, rft_dir, r);
}

static int lines(const char *s) {
  int n = 0;
  for (; *s; s++) n += *s == '\n';
  return n;
}

static void expect_one_line(const rft_outcome *r, const char *needle) {
  if (r->rc != 1 || lines(r->err) != 1 || !strstr(r->err, needle))
    fail_msg("want exit 1 and one line with '%s', got rc %d: %s", needle, r->rc, r->err);
}

static void gen_brick_info_verify(void **state) {
  (void)state;
  rft_outcome r;
  run("rf-gen", "head --size=40 --cell=8 -o D/gen.rfb", &r);
  assert_int_equal(r.rc, 0);
  run("rf-gen", "head --size=40 -o D/h.nrrd", &r);
  assert_int_equal(r.rc, 0);
  run("rf-brick", "build D/h.nrrd -o D/built.rfb --cell=8 --threads=2", &r);
  if (r.rc) fail_msg("%s", r.err);
  /* Streamed from the generator or built from the file: the same bytes. */
  char a[700], b[700];
  size_t na, nb;
  snprintf(a, sizeof a, "%s/gen.rfb", rft_dir);
  snprintf(b, sizeof b, "%s/built.rfb", rft_dir);
  uint8_t *fa = rft_read_file(a, &na), *fb = rft_read_file(b, &nb);
  assert_int_equal(na, nb);
  assert_memory_equal(fa, fb, na);
  free(fa);
  free(fb);
  run("rf-brick", "info D/gen.rfb", &r);
  assert_int_equal(r.rc, 0);
  assert_non_null(strstr(r.out, "40 x 40 x 40 uint8"));
  assert_non_null(strstr(r.out, "125 (5 x 5 x 5) of edge 8"));
  run("rf-brick", "verify D/gen.rfb", &r);
  assert_int_equal(r.rc, 0);
  assert_non_null(strstr(r.out, "all checksums hold"));
  run("rf-brick", "build D/h.nrrd", &r);
  assert_int_equal(r.rc, 2);
  run("rf-brick", "build D/h.nrrd -o D/x.rfb --cell=1", &r);
  assert_int_equal(r.rc, 2);
  run("rf-brick", "frobnicate", &r);
  assert_int_equal(r.rc, 2);
}

static void render_disk_equals_shm(void **state) {
  (void)state;
  const char *trav[] = {"rayfront", "scanline", "spiral", "hilbert"};
  rft_outcome r;
  char args[1024], a[700], b[700];
  for (int t = 0; t < 4; t++) {
    snprintf(args, sizeof args,
             "--provider=shm --volume=D/h.nrrd --cell=8 --cache=3 --workers=2 --size=48 "
             "--frames=2 --traversal=%s --output=D/s-%%d.png --quiet", trav[t]);
    run("rf-render", args, &r);
    if (r.rc) fail_msg("shm: %s", r.err);
    snprintf(args, sizeof args,
             "--provider=disk --volume=D/gen.rfb --cache=%d --workers=%d --io-threads=%d "
             "--size=48 --frames=2 --traversal=%s --output=D/d-%%d.png --stats=D/d.json "
             "--quiet --drop-cache", 1 + t, 1 + t % 2, 1 + t % 3, trav[t]);
    run("rf-render", args, &r);
    if (r.rc) fail_msg("disk: %s", r.err);
    for (int f = 0; f < 2; f++) {
      size_t na, nb;
      snprintf(a, sizeof a, "%s/s-%d.png", rft_dir, f);
      snprintf(b, sizeof b, "%s/d-%d.png", rft_dir, f);
      uint8_t *fa = rft_read_file(a, &na), *fb = rft_read_file(b, &nb);
      assert_non_null(fa);
      assert_int_equal(na, nb);
      assert_memory_equal(fa, fb, na);
      free(fa);
      free(fb);
    }
    char js[700], json[8192];
    snprintf(js, sizeof js, "%s/d.json", rft_dir);
    rft_slurp(js, json, sizeof json);
    assert_non_null(strstr(json, "\"provider\": \"disk\""));
    assert_non_null(strstr(json, "\"decompressions\""));
  }
  run("rf-render", "--provider=disk --volume=D/gen.rfb --cell=12 --size=8 --quiet --output=D/n.png", &r);
  expect_one_line(&r, "--cell=12");
  /* --cell=16 is the default value, but given explicitly it must still agree. */
  run("rf-render", "--provider=disk --volume=D/gen.rfb --cell=16 --size=8 --quiet --output=D/n.png", &r);
  expect_one_line(&r, "--cell=16");
}

/* Bad stores: one line, exit 1, from rf-brick info/verify and rf-render. */
static void bad_stores_one_line_each(void **state) {
  (void)state;
  char good[700], bad[700];
  size_t n;
  rft_outcome r;
  snprintf(good, sizeof good, "%s/gen.rfb", rft_dir);
  snprintf(bad, sizeof bad, "%s/bad.rfb", rft_dir);
  uint8_t *bytes = rft_read_file(good, &n);
  struct {
    size_t len;
    long flip; /* -1: none */
    const char *needle;
  } cases[] = {
      {0, -1, "empty"},
      {5, -1, "truncated"},
      {200, -1, "truncated"},
      {0, 0, "magic"},
      {0, 8, "version"},
      {0, 20, "header (offset 0"},
      {0, 300, "index (offset 128"},
  };
  const char *cmds[][2] = {{"rf-brick", "info D/bad.rfb"},
                           {"rf-brick", "verify D/bad.rfb"},
                           {"rf-render", "--provider=disk --volume=D/bad.rfb --size=16 --quiet --output=D/never.png"}};
  for (size_t i = 0; i < sizeof cases / sizeof *cases; i++) {
    uint8_t *c = malloc(n);
    memcpy(c, bytes, n);
    size_t len = cases[i].len ? cases[i].len : n;
    if (cases[i].flip == 8) c[8] = 7; /* a future version */
    else if (cases[i].flip >= 0) c[cases[i].flip] ^= 0x20;
    assert_int_equal(rft_write_file(bad, c, i == 0 ? 0 : len), 0);
    free(c);
    for (int k = 0; k < 3; k++) {
      run(cmds[k][0], cmds[k][1], &r);
      expect_one_line(&r, cases[i].needle);
    }
  }
  /* A corrupt cell: verify names it; the render fails naming it too. */
  rf_store *d = NULL;
  assert_int_equal(rf_store_open(&d, good, NULL, NULL, 0), RF_OK);
  int64_t cell = rf_store_grid(d)->cells_total / 2; /* the centre: inside the head */
  float lo, hi;
  rf_store_cell_range(d, cell, &lo, &hi);
  assert_true(hi > 0);
  const rf__store_entry *e = rf__store_entry_at(d, cell);
  char want[64];
  snprintf(want, sizeof want, "cell %lld (offset %llu", (long long)cell,
           (unsigned long long)e->offset);
  bytes[e->offset + e->csize - 1] ^= 1;
  rf_store_close(&d);
  assert_int_equal(rft_write_file(bad, bytes, n), 0);
  run("rf-brick", "info D/bad.rfb", &r);
  assert_int_equal(r.rc, 0); /* header and index are sound */
  run("rf-brick", "verify D/bad.rfb", &r);
  assert_int_equal(r.rc, 1);
  assert_non_null(strstr(r.err, want));
  assert_non_null(strstr(r.err, "1 of 125 cells are bad"));
  run("rf-render", "--provider=disk --volume=D/bad.rfb --size=64 --quiet --cache=2 "
      "--tf=ramp:0,0.5,0.1 --output=D/never.png", &r);
  expect_one_line(&r, want);
  run("rf-brick", "verify D/missing.rfb", &r);
  expect_one_line(&r, "No such file");
  free(bytes);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(gen_brick_info_verify),
      cmocka_unit_test(render_disk_equals_shm),
      cmocka_unit_test(bad_stores_one_line_each),
  };
  return cmocka_run_group_tests(tests, rft_setup, rft_teardown);
}
