/* rf-render end to end (the built binary, from RF_TOOLS_DIR): a small raw
 * volume rendered to PNG frames and a stats file; the same frames from
 * another traversal; and bad input (options, missing or short files,
 * unwritable outputs) giving one line on stderr, a non-zero exit and no
 * output file left behind. */
#include <dirent.h>
#include <fcntl.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cmocka.h>
#include <jansson.h>

#include "rf_test_util.h"

static char tool[1024];

/* Run rf-render with the space-separated args ("D/" stands for the test dir). */
static void run(const char *args, rft_outcome *r) { rft_exec(tool, args, rft_dir, r); }


static int count_files(void) {
  int n = 0;
  DIR *d = opendir(rft_dir);
  struct dirent *e;
  while (d && (e = readdir(d)))
    if (strcmp(e->d_name, ".") && strcmp(e->d_name, "..")) {
      n++;
      if (strstr(e->d_name, ".tmp.")) fail_msg("temporary file left: %s", e->d_name);
    }
  if (d) closedir(d);
  return n;
}

static void one_line(const rft_outcome *r, const char *needle) {
  size_t n = strlen(r->err);
  if (strncmp(r->err, "rf-render: ", 11) != 0 || n == 0 || r->err[n - 1] != '\n' ||
      strchr(r->err, '\n') != r->err + n - 1)
    fail_msg("not one 'rf-render: ' line: '%s'", r->err);
  if (needle && !strstr(r->err, needle)) fail_msg("'%s' lacks '%s'", r->err, needle);
}

static char *read_all(const char *path, size_t *n) {
  FILE *f = fopen(path, "rb");
  if (!f) fail_msg("missing %s", path);
  fseek(f, 0, SEEK_END);
  long len = ftell(f);
  rewind(f);
  char *buf = malloc((size_t)len);
  assert_non_null(buf);
  assert_int_equal(fread(buf, 1, (size_t)len, f), (size_t)len);
  fclose(f);
  *n = (size_t)len;
  return buf;
}

#define VOL "--volume=D/v.raw --dims=16,16,16 --dtype=uint8 --size=32 --cell=8 --workers=2 "

static void test_render(void **state) {
  (void)state;
  rft_outcome r;
  int before = count_files();
  run(VOL "--frames=3 --cache=2 --output=D/f-%d.png --stats=D/s.json", &r);
  if (r.rc != 0) fail_msg("rc %d: %s", r.rc, r.err);
  assert_non_null(strstr(r.out, "rf-render: 3 frames -> "));
  assert_non_null(strstr(r.out, "f-%d.png, stats -> "));
  assert_non_null(strstr(r.out, "Msamples/s)\n"));
  assert_int_equal(count_files(), before + 4);

  json_error_t je;
  char path[1100];
  snprintf(path, sizeof path, "%s/s.json", rft_dir);
  json_t *j = json_load_file(path, 0, &je);
  assert_non_null(j);
  assert_int_equal(json_integer_value(json_object_get(j, "frames")), 3);
  assert_int_equal(json_integer_value(json_object_get(j, "workers")), 2);
  assert_int_equal(json_integer_value(json_object_get(j, "cell")), 8);
  assert_int_equal(json_integer_value(json_object_get(j, "cells_total")), 8);
  assert_int_equal(json_integer_value(json_object_get(j, "cache_cells")), 2);
  assert_string_equal(json_string_value(json_object_get(j, "provider")), "shm");
  assert_string_equal(json_string_value(json_object_get(j, "traversal")), "rayfront");
  assert_int_equal(json_integer_value(json_object_get(j, "refetches")), 0);
  assert_int_equal(json_integer_value(json_object_get(j, "fetches")),
                   json_integer_value(json_object_get(j, "cells_needed")) +
                       json_integer_value(json_object_get(j, "wasted_fetches")));
  assert_true(json_integer_value(json_object_get(j, "samples")) > 0);
  assert_int_equal(json_array_size(json_object_get(j, "per_worker")), 2);
  json_decref(j);

  /* Another traversal, quiet: the same bytes, nothing on stdout. */
  run(VOL "--frames=3 --traversal=scanline --output=D/g-%d.png --quiet", &r);
  if (r.rc != 0) fail_msg("rc %d: %s", r.rc, r.err);
  assert_string_equal(r.out, "");
  for (int f = 0; f < 3; f++) {
    size_t na, nb;
    char pa[1100], pb[1100];
    snprintf(pa, sizeof pa, "%s/f-%d.png", rft_dir, f);
    snprintf(pb, sizeof pb, "%s/g-%d.png", rft_dir, f);
    char *a = read_all(pa, &na), *b = read_all(pb, &nb);
    assert_int_equal(na, nb);
    assert_memory_equal(a, b, na);
    free(a);
    free(b);
  }

  /* --no-output: no frame is written (only the stats), with the counts of
   * the run that wrote them. */
  int files = count_files();
  run(VOL "--frames=3 --cache=2 --no-output --stats=D/n.json", &r);
  if (r.rc != 0) fail_msg("rc %d: %s", r.rc, r.err);
  assert_non_null(strstr(r.out, "rf-render: 3 frames -> (not written), stats -> "));
  assert_int_equal(count_files(), files + 1);
  snprintf(path, sizeof path, "%s/n.json", rft_dir);
  json_t *n = json_load_file(path, 0, &je);
  assert_non_null(n);
  snprintf(path, sizeof path, "%s/s.json", rft_dir);
  j = json_load_file(path, 0, &je);
  assert_non_null(j);
  const char *same[] = {"rays", "samples", "fetches", "cells_needed", "phases"};
  for (size_t k = 0; k < sizeof same / sizeof same[0]; k++)
    assert_int_equal(json_integer_value(json_object_get(n, same[k])),
                     json_integer_value(json_object_get(j, same[k])));
  json_decref(n);
  json_decref(j);

  /* Wave images, one per layer. */
  run(VOL "--output=D/one.png --wave=D/w-%d.png --quiet", &r);
  if (r.rc != 0) fail_msg("rc %d: %s", r.rc, r.err);
  snprintf(path, sizeof path, "%s/w-0.png", rft_dir);
  assert_int_equal(access(path, F_OK), 0);
}

static void test_bad_input(void **state) {
  (void)state;
  rft_outcome r;
  int before = count_files();
  static const struct {
    const char *args;
    int rc;
    const char *needle;
  } cases[] = {
      {VOL "--cell=0 --output=D/x.png", 2, "--cell: '0'"},
      {VOL "--frobnicate", 2, "--frobnicate"},
      {"--volume=D/none.raw --dims=16,16,16 --dtype=uint8 --output=D/x.png", 1, "none.raw"},
      /* Dims larger than the file. */
      {"--volume=D/v.raw --dims=32,32,32 --dtype=uint8 --output=D/x.png", 1, "v.raw"},
      /* Unwritable outputs: nothing is left, not even the frames before the stats. */
      {VOL "--frames=2 --output=D/h-%d.png --stats=D/nodir/s.json", 1, "nodir/s.json"},
      {VOL "--output=D/nodir/x.png", 1, "nodir/x.png"},
  };
  for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
    run(cases[i].args, &r);
    assert_int_equal(r.rc, cases[i].rc);
    one_line(&r, cases[i].needle);
  }
  assert_int_equal(count_files(), before);
  run("--help", &r);
  assert_int_equal(r.rc, 0);
  assert_non_null(strstr(r.out, "--volume=PATH"));
}

static int setup(void **state) {
  (void)state;
  const char *tools = getenv("RF_TOOLS_DIR");
  if (!tools || rft_scratch_open("test-cli") != 0) return -1;
  snprintf(tool, sizeof tool, "%s/rf-render", tools);
  /* A 16^3 uint8 ball: 200 inside radius 6, 0 outside. */
  uint8_t v[16 * 16 * 16];
  for (int z = 0; z < 16; z++)
    for (int y = 0; y < 16; y++)
      for (int x = 0; x < 16; x++) {
        double dx = x - 7.5, dy = y - 7.5, dz = z - 7.5;
        v[x + 16 * (y + 16 * z)] = dx * dx + dy * dy + dz * dz < 36 ? 200 : 0;
      }
  char path[1100];
  snprintf(path, sizeof path, "%s/v.raw", rft_dir);
  FILE *f = fopen(path, "wb");
  if (!f || fwrite(v, 1, sizeof v, f) != sizeof v) return -1;
  return fclose(f);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_render),
      cmocka_unit_test(test_bad_input),
  };
  return cmocka_run_group_tests(tests, setup, rft_teardown);
}
