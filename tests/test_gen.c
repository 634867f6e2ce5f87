/* Tests of the synthetic data sets (gen.h) and the rf-gen tool: names and
 * presets, the 252-vertex geodesic layout, slab == planes of the whole
 * volume, determinism, what each data set looks like (head: background 0,
 * skull brighter than brain; spheres: 252 separate blobs; transparent: in
 * [20, 200] everywhere), argument checks, and rf-gen's output and errors. */
#define _GNU_SOURCE
#include <math.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/wait.h>

#include <cmocka.h>

#include "gen_internal.h"
#include "rayfront/rayfront.h"
#define RFT_TAG "gen"
#include "rf_test_util.h"

static const rf_dataset all[] = {RF_DATASET_TRANSPARENT, RF_DATASET_HEAD, RF_DATASET_SPHERES};
static rf_volume *gen(rf_dataset d, int64_t x, int64_t y, int64_t z) {
  const int64_t dims[3] = {x, y, z};
  rf_volume *v = NULL;
  assert_int_equal(rf_dataset_volume(d, dims, &v), RF_OK);
  return v;
}

static uint8_t at(const rf_volume *v, int64_t i, int64_t j, int64_t k) {
  return (uint8_t)rf_volume_value(v, i, j, k);
}

static void test_names(void **state) {
  (void)state;
  const char *names[] = {"transparent", "head", "spheres"};
  rf_dataset d;
  for (int i = 0; i < 3; i++) {
    assert_int_equal(rf_dataset_parse(names[i], &d), RF_OK);
    assert_int_equal(d, all[i]);
    assert_string_equal(rf_dataset_name(all[i]), names[i]);
    assert_string_equal(rf_dataset_tf(all[i]), names[i]);
  }
  assert_int_equal(rf_dataset_parse("Head", &d), RF_EINVAL);
  assert_int_equal(rf_dataset_parse(NULL, &d), RF_EINVAL);
  assert_null(rf_dataset_name((rf_dataset)0));
  assert_null(rf_dataset_tf((rf_dataset)42));
}

static void test_geodesic(void **state) {
  (void)state;
  double v[300][3];
  for (int f = 1; f <= 5; f++) {
    int n = rf__geodesic_vertices(f, v, 300);
    assert_int_equal(n, 10 * f * f + 2);
    double dmin = 10;
    for (int a = 0; a < n; a++) {
      assert_true(fabs(v[a][0] * v[a][0] + v[a][1] * v[a][1] + v[a][2] * v[a][2] - 1) < 1e-12);
      for (int b = a + 1; b < n; b++) {
        double dx = v[a][0] - v[b][0], dy = v[a][1] - v[b][1], dz = v[a][2] - v[b][2];
        dmin = fmin(dmin, sqrt(dx * dx + dy * dy + dz * dz));
      }
    }
    assert_true(dmin > 0.5 / f); /* distinct and evenly spread */
  }
  assert_int_equal(rf__geodesic_vertices(5, v, 252), 252);
  assert_int_equal(rf__geodesic_vertices(5, v, 251), -1);
  assert_int_equal(rf__geodesic_vertices(0, v, 300), -1);
}

/* Any slab equals the same planes of the whole volume, odd shapes included. */
static void test_slab_equals_whole(void **state) {
  (void)state;
  const int64_t dims[3] = {37, 29, 23};
  const int64_t cuts[][2] = {{0, 1}, {5, 7}, {22, 1}, {11, 12}, {0, 23}};
  size_t plane = 37 * 29;
  uint8_t *slab = malloc(plane * 23);
  assert_non_null(slab);
  for (int d = 0; d < 3; d++) {
    rf_volume *v = gen(all[d], dims[0], dims[1], dims[2]);
    const uint8_t *w = rf_volume_cdata(v);
    for (size_t c = 0; c < sizeof cuts / sizeof cuts[0]; c++) {
      memset(slab, 0xEE, plane * 23);
      assert_int_equal(rf_dataset_slab(all[d], dims, cuts[c][0], cuts[c][1], slab), RF_OK);
      assert_memory_equal(slab, w + (size_t)cuts[c][0] * plane, (size_t)cuts[c][1] * plane);
      if (cuts[c][1] < 23)
        assert_int_equal(slab[(size_t)cuts[c][1] * plane], 0xEE); /* no overrun */
    }
    const rf_volume_info *in = rf_volume_get_info(v);
    assert_int_equal(in->dtype, RF_DTYPE_UINT8);
    assert_true(in->spacing[0] == 1 && in->spacing[1] == 1 && in->spacing[2] == 1);
    rf_volume_close(&v);
  }
  free(slab);
}

static void test_deterministic(void **state) {
  (void)state;
  for (int d = 0; d < 3; d++) {
    rf_volume *a = gen(all[d], 40, 33, 20), *b = gen(all[d], 40, 33, 20);
    assert_memory_equal(rf_volume_cdata(a), rf_volume_cdata(b), 40 * 33 * 20);
    rf_volume_close(&a);
    rf_volume_close(&b);
  }
}

static void test_slab_arguments(void **state) {
  (void)state;
  const int64_t dims[3] = {4, 4, 4}, zero[3] = {4, 0, 4},
                huge[3] = {1LL << 40, 1LL << 40, 1LL << 40};
  uint8_t buf[64];
  assert_int_equal(rf_dataset_slab(RF_DATASET_HEAD, dims, 0, 0, buf), RF_OK);
  assert_int_equal(rf_dataset_slab(RF_DATASET_HEAD, dims, -1, 1, buf), RF_ERANGE);
  assert_int_equal(rf_dataset_slab(RF_DATASET_HEAD, dims, 3, 2, buf), RF_ERANGE);
  assert_int_equal(rf_dataset_slab(RF_DATASET_HEAD, dims, 0, -1, buf), RF_ERANGE);
  assert_int_equal(rf_dataset_slab(RF_DATASET_HEAD, dims, 1, INT64_MAX, buf), RF_ERANGE);
  assert_int_equal(rf_dataset_slab(RF_DATASET_HEAD, zero, 0, 1, buf), RF_ERANGE);
  assert_int_equal(rf_dataset_slab(RF_DATASET_HEAD, huge, 0, 1, buf), RF_EOVERFLOW);
  assert_int_equal(rf_dataset_slab((rf_dataset)9, dims, 0, 1, buf), RF_EINVAL);
  assert_int_equal(rf_dataset_slab(RF_DATASET_HEAD, NULL, 0, 1, buf), RF_EINVAL);
  assert_int_equal(rf_dataset_slab(RF_DATASET_HEAD, dims, 0, 1, NULL), RF_EINVAL);
  rf_volume *v = (rf_volume *)(uintptr_t)1;
  assert_int_equal(rf_dataset_volume((rf_dataset)0, dims, &v), RF_EINVAL);
  assert_null(v);
  assert_int_equal(rf_dataset_volume(RF_DATASET_HEAD, zero, &v), RF_ERANGE);
  assert_int_equal(rf_dataset_volume(RF_DATASET_HEAD, dims, NULL), RF_EINVAL);
}

static void test_head(void **state) {
  (void)state;
  const int n = 96;
  rf_volume *v = gen(RF_DATASET_HEAD, n, n, n);
  for (int c = 0; c < 8; c++)
    assert_int_equal(at(v, (c & 1) * (n - 1), (c >> 1 & 1) * (n - 1), (c >> 2) * (n - 1)), 0);
  int brain = at(v, n / 2, n / 2, n / 2), skull = 0;
  for (int i = n / 2; i < n; i++)
    skull = skull > at(v, i, n / 2, n / 2) ? skull : at(v, i, n / 2, n / 2);
  assert_true(brain >= 100 && brain <= 130);
  assert_true(skull >= 240);
  assert_true(skull > brain + 100);
  /* a ventricle: normalised (-0.22, 0, 0) -> voxel i = (p + 1) n / 2 - .5 */
  int vent = at(v, (int)((1 - 0.22) * n / 2), n / 2, n / 2);
  assert_true(vent >= 30 && vent <= 50);
  /* smooth edges: between the last skull voxel and the first background
   * voxel on the x axis lies at least one voxel of an intermediate value */
  int last_skull = 0, first_bg = n;
  for (int i = n / 2; i < n; i++) {
    if (at(v, i, n / 2, n / 2) >= 240) last_skull = i;
    if (at(v, i, n / 2, n / 2) == 0 && first_bg == n) first_bg = i;
  }
  assert_true(first_bg - last_skull >= 2);
  int mid = at(v, last_skull + 1, n / 2, n / 2);
  assert_true(mid > 10 && mid < 240);
  rf_volume_close(&v);
}

static void test_transparent(void **state) {
  (void)state;
  rf_volume *v = gen(RF_DATASET_TRANSPARENT, 64, 48, 40);
  double lo, hi;
  rf_volume_minmax(v, &lo, &hi);
  assert_true(lo >= 20 && hi <= 200);
  assert_true(hi - lo > 50); /* not constant */
  rf_volume_close(&v);
}

/* Connected components (6-neighbour) of voxels above threshold. */
static int count_blobs(const rf_volume *v, int thr) {
  const int64_t *d = rf_volume_get_info(v)->dims;
  size_t n = (size_t)(d[0] * d[1] * d[2]), top = 0;
  const uint8_t *x = rf_volume_cdata(v);
  uint8_t *seen = calloc(n, 1);
  size_t *stack = malloc(n * sizeof *stack);
  int blobs = 0;
  assert_true(seen && stack);
  const int64_t step[3] = {1, d[0], d[0] * d[1]};
  for (size_t s = 0; s < n; s++) {
    if (seen[s] || x[s] <= thr) continue;
    blobs++;
    seen[s] = 1, stack[top++] = s;
    while (top) {
      size_t p = stack[--top];
      int64_t c[3] = {(int64_t)p % d[0], (int64_t)p / d[0] % d[1], (int64_t)p / step[2]};
      for (int a = 0; a < 3; a++)
        for (int sg = -1; sg <= 1; sg += 2) {
          if (c[a] + sg < 0 || c[a] + sg >= d[a]) continue;
          size_t q = (size_t)((int64_t)p + sg * step[a]);
          if (!seen[q] && x[q] > thr) seen[q] = 1, stack[top++] = q;
        }
    }
  }
  free(seen);
  free(stack);
  return blobs;
}

static void test_spheres(void **state) {
  (void)state;
  const int n = 128;
  rf_volume *v = gen(RF_DATASET_SPHERES, n, n, n);
  double lo, hi;
  rf_volume_minmax(v, &lo, &hi);
  assert_true(lo == 0 && hi >= 195 && hi <= 205);
  assert_int_equal(at(v, 0, 0, 0), 0);
  assert_int_equal(at(v, n / 2, n / 2, n / 2), 0); /* hollow shell of spheres */
  assert_int_equal(count_blobs(v, 100), 252);
  assert_int_equal(count_blobs(v, 0), 252); /* even their smooth edges never touch */
  rf_volume_close(&v);
}

/* ---- rf-gen ----------------------------------------------------------- */

/* Run rf-gen with args; its stderr goes to err (NUL-terminated). */
static int run_gen(const char *args, char *err, size_t errlen) {
  const char *tools = getenv("RF_TOOLS_DIR");
  char cmd[2048], errfile[512];
  if (!tools) tools = "tools";
  snprintf(errfile, sizeof errfile, "%s/stderr.txt", rft_dir);
  snprintf(cmd, sizeof cmd, "'%s/rf-gen' %s >/dev/null 2>'%s'", tools, args, errfile);
  int rc = rft_shell(cmd);
  rft_slurp(errfile, err, errlen);
  remove(errfile);
  return rc;
}

static void test_rf_gen_writes(void **state) {
  (void)state;
  char args[1024], out[512], err[1024];
  snprintf(out, sizeof out, "%s/s.nrrd", rft_dir);
  snprintf(args, sizeof args, "spheres --size=20,16,12 -o '%s'", out);
  assert_int_equal(run_gen(args, err, sizeof err), 0);
  rf_volume *r = NULL, *v = gen(RF_DATASET_SPHERES, 20, 16, 12);
  assert_int_equal(rf_volume_read(out, NULL, &r, err, sizeof err), RF_OK);
  assert_memory_equal(rf_volume_cdata(r), rf_volume_cdata(v), 20 * 16 * 12);
  rf_volume_close(&r);
  rf_volume_close(&v);
  snprintf(args, sizeof args, "--output='%s' head --size 9", out);
  assert_int_equal(run_gen(args, err, sizeof err), 0);
  assert_int_equal(rf_volume_read(out, NULL, &r, err, sizeof err), RF_OK);
  assert_true(rf_volume_get_info(r)->dims[0] == 9 && rf_volume_get_info(r)->dims[2] == 9);
  rf_volume_close(&r);
  remove(out);
  assert_int_equal(run_gen("--help", err, sizeof err), 0);
}

static void test_rf_gen_errors(void **state) {
  (void)state;
  static const struct {
    const char *args, *word;
    int rc;
  } cases[] = {
      {"nothing -o X/a.nrrd", "unknown data set 'nothing'", 2},
      {"head --size=0 -o X/a.nrrd", "bad size '0'", 2},
      {"head --size=-4 -o X/a.nrrd", "bad size '-4'", 2},
      {"head --size=abc -o X/a.nrrd", "bad size 'abc'", 2},
      {"head --size=99999999999999999999 -o X/a.nrrd", "bad size", 2},
      {"head --size=4097 -o X/a.nrrd", "bad size '4097'", 2},
      {"head --size=8,8 -o X/a.nrrd", "bad size '8,8'", 2},
      {"head --size=8,8,8,8 -o X/a.nrrd", "bad size", 2},
      {"head --size=8,,8 -o X/a.nrrd", "bad size", 2},
      {"head --colour=red -o X/a.nrrd", "unknown option --colour", 2},
      {"head --size=8", "missing -o", 2},
      {"--size=8 -o X/a.nrrd", "missing data set", 2},
      {"head spheres -o X/a.nrrd", "unexpected argument spheres", 2},
      {"head --size=8 -o X/no/such/dir/a.nrrd", "a.nrrd", 1},
      {"head --size=8 --cell=1 -o X/a.rfb", "bad --cell", 2},
      {"head --size=8 -o X/no/such/dir/a.rfb", "a.rfb", 1},
      {"head -o", "missing value", 2},
  };
  for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
    char args[1024], err[1024], *x;
    snprintf(args, sizeof args, "%s", cases[i].args);
    if ((x = strstr(args, "X/"))) { /* X/ stands for the test directory */
      char rest[512];
      snprintf(rest, sizeof rest, "%s", x + 2);
      snprintf(x, sizeof args - (size_t)(x - args), "'%s/%s'", rft_dir, rest);
    }
    int rc = run_gen(args, err, sizeof err);
    if (rc != cases[i].rc || !strstr(err, cases[i].word) || strncmp(err, "rf-gen: ", 8) != 0)
      print_error("rf-gen %s: rc %d, stderr '%s'\n", args, rc, err);
    assert_int_equal(rc, cases[i].rc);
    assert_non_null(strstr(err, cases[i].word));
    assert_int_equal(strchr(err, '\n') - err, (long)strlen(err) - 1); /* one line */
  }
  FILE *f = fopen(rft_dir, "r");
  assert_non_null(f); /* the directory is still there, and holds nothing */
  fclose(f);
  char path[512];
  snprintf(path, sizeof path, "%s/a.nrrd", rft_dir);
  assert_null(fopen(path, "rb"));
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_names),
      cmocka_unit_test(test_geodesic),
      cmocka_unit_test(test_slab_equals_whole),
      cmocka_unit_test(test_deterministic),
      cmocka_unit_test(test_slab_arguments),
      cmocka_unit_test(test_head),
      cmocka_unit_test(test_transparent),
      cmocka_unit_test(test_spheres),
      cmocka_unit_test(test_rf_gen_writes),
      cmocka_unit_test(test_rf_gen_errors),
  };
  return cmocka_run_group_tests(tests, rft_setup, rft_teardown);
}
