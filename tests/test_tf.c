/* Transfer functions: the ramp's table, spec and range validation, presets,
 * JSON files, opacity correction, and exact empty-range detection checked
 * against a sampler-style lookup. */
#include <math.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cmocka.h>

#define RFT_TAG "test-tf"
#include "rf_test_util.h"

#include "rayfront/tf.h"

#define N RF_TF_TABLE

static rf_tf *parse_ok(const char *spec) {
  rf_tf *tf = NULL;
  char e[256] = "";
  rf_status st = rf_tf_parse(spec, &tf, e, sizeof e);
  if (st != RF_OK) fail_msg("rf_tf_parse(%s): %s", spec, e);
  assert_non_null(tf);
  return tf;
}

static void expect_bad(const char *spec, rf_status want, const char *needle) {
  rf_tf *tf = (rf_tf *)&tf;
  char e[256] = "";
  rf_status st = rf_tf_parse(spec, &tf, e, sizeof e);
  if (st != want) fail_msg("rf_tf_parse(%s) gave %d, want %d (%s)", spec, st, want, e);
  assert_null(tf);
  assert_true(strlen(e) > 0);
  assert_null(strchr(e, '\n'));
  if (needle && !strstr(e, needle)) fail_msg("'%s' lacks '%s'", e, needle);
}

/* The sampler's lookup: the same float arithmetic rf_tf_range_is_empty models. */
static float lookup_alpha(const rf_tf *tf, float v) {
  float lo, inv;
  const float *t = rf_tf_table(tf);
  rf_tf_scale(tf, &lo, &inv);
  float s = (v - lo) * inv;
  s = s < 0.0f ? 0.0f : s > 1.0f ? 1.0f : s;
  float x = s * (float)(N - 1);
  int i = (int)x;
  if (i > N - 2) i = N - 2;
  float f = x - (float)i;
  return t[4 * i + 3] + f * (t[4 * (i + 1) + 3] - t[4 * i + 3]);
}

static void test_ramp_table(void **state) {
  (void)state;
  rf_tf *tf = parse_ok("ramp:0.25,0.75,0.5");
  assert_null(rf_tf_table(tf)); /* not prepared yet */
  assert_int_equal(rf_tf_prepare(tf, 1.0), RF_OK);
  const float *t = rf_tf_table(tf);
  assert_non_null(t);
  for (int i = 0; i < N; i++) {
    double s = (double)i / (N - 1);
    double a = s <= 0.25 ? 0 : s >= 0.75 ? 0.5 : 0.5 * (s - 0.25) / 0.5;
    assert_float_equal(t[4 * i], s, 1e-6);
    assert_float_equal(t[4 * i + 1], s, 1e-6);
    assert_float_equal(t[4 * i + 2], s, 1e-6);
    assert_float_equal(t[4 * i + 3], a, 1e-6);
    if (s <= 0.25) assert_true(t[4 * i + 3] == 0.0f && !signbit(t[4 * i + 3]));
  }
  double lo, hi;
  rf_tf_get_range(tf, &lo, &hi);
  assert_true(lo == 0 && hi == 1);
  assert_int_equal(rf_tf_range_is_set(tf), 0);
  rf_tf_close(&tf);
  assert_null(tf);
  rf_tf_close(&tf);
  rf_tf_close(NULL);
}

static void test_ramp_edges(void **state) {
  (void)state;
  rf_tf *tf = parse_ok("ramp:0,1,1");
  assert_int_equal(rf_tf_prepare(tf, 0.5), RF_OK);
  const float *t = rf_tf_table(tf);
  assert_true(t[3] == 0.0f);
  assert_true(t[4 * (N - 1) + 3] == 1.0f); /* alpha 1 stays 1 */
  assert_true(t[4 * 1 + 3] > 0.0f);
  rf_tf_close(&tf);
  tf = parse_ok("ramp:0.1,0.9,0");
  assert_int_equal(rf_tf_prepare(tf, 2.0), RF_OK);
  for (int i = 0; i < N; i++) assert_true(rf_tf_table(tf)[4 * i + 3] == 0.0f);
  assert_true(rf_tf_range_is_empty(tf, -1e30f, 1e30f));
  rf_tf_close(&tf);
}

static void test_ramp_bad(void **state) {
  (void)state;
  static const char *const einval[] = {
      "ramp:",          "ramp:0.1,0.9",     "ramp:0.1,0.9,1,2", "ramp:nan,0.9,1",
      "ramp:0.1,inf,1", "ramp:0.1x,0.9,1",  "ramp: 0.1,0.9,1",  "ramp:0.1,,1",
      "ramp:0.1,0.9,",  "ramp:,0.9,1",      "ramp:1e999,0.9,1", "ramp:0.1;0.9;1",
      "ramp:0.1,0.9,1 ", "ramp:0.1,0.9,-nan"};
  for (size_t i = 0; i < sizeof einval / sizeof einval[0]; i++)
    expect_bad(einval[i], RF_EINVAL, "ramp:");
  expect_bad("ramp:0.9,0.1,1", RF_ERANGE, "0 <= A < B <= 1");
  expect_bad("ramp:0.5,0.5,1", RF_ERANGE, "0 <= A < B <= 1");
  expect_bad("ramp:-0.1,0.9,1", RF_ERANGE, "0 <= A < B <= 1");
  expect_bad("ramp:0.1,1.1,1", RF_ERANGE, "0 <= A < B <= 1");
  expect_bad("ramp:0.1,0.9,1.5", RF_ERANGE, "0 <= K <= 1");
  expect_bad("ramp:0.1,0.9,-0.5", RF_ERANGE, "0 <= K <= 1");
  expect_bad("", RF_EINVAL, NULL);
  expect_bad("Head", RF_EINVAL, "unknown transfer function 'Head'");
  expect_bad("file:", RF_EINVAL, NULL);
  rf_tf *tf = (rf_tf *)1;
  assert_int_equal(rf_tf_parse(NULL, &tf, NULL, 0), RF_EINVAL);
  assert_null(tf);
  assert_int_equal(rf_tf_parse("ramp:0.1,0.9,1", NULL, NULL, 0), RF_EINVAL);
}

static void test_prepare(void **state) {
  (void)state;
  rf_tf *tf = parse_ok("ramp:0,1,0.8");
  assert_int_equal(rf_tf_prepare(tf, 0), RF_EINVAL);
  assert_int_equal(rf_tf_prepare(tf, -1), RF_EINVAL);
  assert_int_equal(rf_tf_prepare(tf, NAN), RF_EINVAL);
  assert_int_equal(rf_tf_prepare(tf, INFINITY), RF_EINVAL);
  const double dts[] = {0.25, 0.5, 1.0, 3.0};
  for (size_t k = 0; k < 4; k++) {
    assert_int_equal(rf_tf_prepare(tf, dts[k]), RF_OK);
    const float *t = rf_tf_table(tf);
    for (int i = 0; i < N; i++) {
      double a = 0.8 * i / (N - 1);
      double want = 1 - pow(1 - (double)(float)a, dts[k]);
      assert_float_equal(t[4 * i + 3], want, 1e-6);
      assert_float_equal(t[4 * i], (double)i / (N - 1), 1e-6); /* colour unchanged */
    }
  }
  rf_tf_close(&tf);
}

static void test_range(void **state) {
  (void)state;
  rf_tf *tf = parse_ok("ramp:0.1,0.9,1");
  assert_int_equal(rf_tf_set_range(tf, 10, 20), RF_OK);
  float lo, inv;
  rf_tf_scale(tf, &lo, &inv);
  assert_true(lo == 10.0f && inv == (float)(1.0 / 10.0));
  assert_int_equal(rf_tf_set_range(tf, 20, 10), RF_EINVAL);
  assert_int_equal(rf_tf_set_range(tf, 5, 5), RF_EINVAL);
  assert_int_equal(rf_tf_set_range(tf, NAN, 5), RF_EINVAL);
  assert_int_equal(rf_tf_set_range(tf, 0, INFINITY), RF_EINVAL);
  assert_int_equal(rf_tf_set_range(tf, 0, 1e-300), RF_ERANGE);
  assert_int_equal(rf_tf_set_range(tf, -1e39, 0), RF_ERANGE);
  assert_int_equal(rf_tf_set_range(tf, -1e300, 1e300), RF_ERANGE);
  double dlo, dhi;
  rf_tf_get_range(tf, &dlo, &dhi);
  assert_true(dlo == 10 && dhi == 20); /* failures leave the range alone */
  assert_int_equal(rf_tf_range_is_set(tf), 0);
  rf_tf_close(&tf);
}

/* spec parses with the range [lo, hi] set, and prepares for step. */
static rf_tf *parse_ranged(const char *spec, double lo, double hi, double step) {
  rf_tf *tf = parse_ok(spec);
  double l, h;
  rf_tf_get_range(tf, &l, &h);
  assert_true(l == lo && h == hi);
  assert_int_equal(rf_tf_range_is_set(tf), 1);
  assert_int_equal(rf_tf_prepare(tf, step), RF_OK);
  return tf;
}

static void test_presets(void **state) {
  (void)state;
  const char *names[] = {"head", "spheres", "transparent"};
  for (int k = 0; k < 3; k++) {
    rf_tf *tf = parse_ranged(names[k], 0, 255, 0.5);
    rf_tf_close(&tf);
  }
  rf_tf *head = parse_ok("head");
  assert_int_equal(rf_tf_prepare(head, 1.0), RF_OK);
  assert_true(lookup_alpha(head, 0) == 0.0f);            /* background clear */
  assert_true(rf_tf_range_is_empty(head, 0, 10));
  assert_true(lookup_alpha(head, 40) > 0.05f);           /* ventricles stand out */
  assert_true(lookup_alpha(head, 115) > 0.0f && lookup_alpha(head, 115) < 0.05f);
  assert_true(lookup_alpha(head, 250) > lookup_alpha(head, 115)); /* skull: a shell */
  assert_true(lookup_alpha(head, 250) < 0.1f);           /* that shows the inside */
  const float *t = rf_tf_table(head);
  int brain = (int)(115.0 / 255 * (N - 1));
  assert_true(t[4 * brain] > t[4 * brain + 2]); /* brain reddish */
  rf_tf_close(&head);

  rf_tf *sp = parse_ok("spheres");
  assert_int_equal(rf_tf_prepare(sp, 1.0), RF_OK);
  assert_true(rf_tf_range_is_empty(sp, 0, 50));
  assert_true(lookup_alpha(sp, 200) > 0.5f);
  rf_tf_close(&sp);

  rf_tf *tr = parse_ok("transparent");
  const double dts[] = {0.1, 0.5, 1.0};
  for (int k = 0; k < 3; k++) {
    assert_int_equal(rf_tf_prepare(tr, dts[k]), RF_OK);
    for (int i = 0; i < N; i++) {
      float a = rf_tf_table(tr)[4 * i + 3];
      assert_true(a > 0.0f && a < 0.003f);
    }
    assert_false(rf_tf_range_is_empty(tr, 0, 0));
    assert_false(rf_tf_range_is_empty(tr, 255, 255));
    assert_false(rf_tf_range_is_empty(tr, -100, -50));
  }
  rf_tf_close(&tr);
}

/* Random ranges: whenever rf_tf_range_is_empty says yes, the sampler's lookup
 * gives exactly 0 at every tested value in the range (ends, neighbours of
 * the ends, and points between). */
static void check_empty_exact(rf_tf *tf, float span_lo, float span_hi, int trials) {
  uint64_t rng = 12345;
  int empties = 0, nonempties = 0;
  for (int k = 0; k < trials; k++) {
    rng = rng * 6364136223846793005ull + 1442695040888963407ull;
    float u = (float)((rng >> 40) & 0xFFFFFF) / 16777216.0f;
    rng = rng * 6364136223846793005ull + 1442695040888963407ull;
    float w = (float)((rng >> 40) & 0xFFFFFF) / 16777216.0f;
    float a = span_lo + (span_hi - span_lo) * u;
    float b = a + (span_hi - span_lo) * w * w * 0.2f;
    if (!rf_tf_range_is_empty(tf, a, b)) {
      nonempties++;
      continue;
    }
    empties++;
    const float probes[] = {a, b, nextafterf(a, b), nextafterf(b, a)};
    for (int p = 0; p < 4; p++) assert_true(lookup_alpha(tf, probes[p]) == 0.0f);
    for (int j = 0; j <= 64; j++) assert_true(lookup_alpha(tf, a + (b - a) * (float)j / 64) == 0.0f);
  }
  assert_true(empties > 0);
  assert_true(nonempties > 0);
}

static void test_empty_exact(void **state) {
  (void)state;
  rf_tf *tf = parse_ok("ramp:0.5,0.9,1");
  assert_int_equal(rf_tf_prepare(tf, 0.5), RF_OK);
  assert_true(rf_tf_range_is_empty(tf, 0, 0.4f));
  assert_true(rf_tf_range_is_empty(tf, -5, 0.4f)); /* clamped below */
  assert_false(rf_tf_range_is_empty(tf, 0, 0.5f)); /* 0.5 interpolates into entry 512 */
  assert_true(lookup_alpha(tf, 0.5f) > 0.0f);
  assert_false(rf_tf_range_is_empty(tf, 0.95f, 0.96f));
  assert_false(rf_tf_range_is_empty(tf, 2, 3)); /* clamped above: K */
  assert_false(rf_tf_range_is_empty(tf, NAN, 0.1f));
  assert_false(rf_tf_range_is_empty(tf, 0.1f, NAN));
  assert_false(rf_tf_range_is_empty(tf, 0.3f, 0.2f));
  check_empty_exact(tf, -0.2f, 1.2f, 20000);
  assert_int_equal(rf_tf_set_range(tf, -1000, 3000), RF_OK);
  check_empty_exact(tf, -1500, 3500, 20000);
  rf_tf_close(&tf);

  rf_tf *head = parse_ok("head");
  assert_int_equal(rf_tf_prepare(head, 0.5), RF_OK);
  check_empty_exact(head, 0, 255, 20000);
  rf_tf_close(&head);

  rf_tf *unprepared = parse_ok("ramp:0.5,0.9,1");
  assert_false(rf_tf_range_is_empty(unprepared, 0, 0.1f));
  rf_tf_close(&unprepared);
}

/* ---- JSON files ---- */

static void test_json_file(void **state) {
  (void)state;
  const char *p = rft_write_text(
      "ok.json",
      "{\"comment\": \"test\", \"range\": [100, 200],\n"
      " \"points\": [[0, 0, 0, 0, 0], [0.5, 1, 0.5, 0, 0], [1, 1, 1, 1, 1]]}\n");
  char spec[600];
  snprintf(spec, sizeof spec, "file:%s", p);
  const char *specs[] = {spec, p};
  for (int k = 0; k < 2; k++) {
    rf_tf *tf = parse_ranged(specs[k], 100, 200, 1.0);
    const float *t = rf_tf_table(tf);
    for (int i = 0; i < N; i++) {
      double s = (double)i / (N - 1);
      double r = s < 0.5 ? 2 * s : 1, g = s < 0.5 ? s : s, b = s < 0.5 ? 0 : 2 * (s - 0.5);
      double a = s <= 0.5 ? 0 : 2 * (s - 0.5);
      assert_float_equal(t[4 * i], r, 1e-5);
      assert_float_equal(t[4 * i + 1], g, 1e-5);
      assert_float_equal(t[4 * i + 2], b, 1e-5);
      assert_float_equal(t[4 * i + 3], a, 1e-5);
    }
    assert_true(rf_tf_range_is_empty(tf, 0, 140));
    rf_tf_close(&tf);
  }
  /* Without "range": the default [0, 1], not set; constant beyond the ends. */
  p = rft_write_text("norange.json", "{\"points\": [[0.25, 1, 0, 0, 0.5], [0.75, 0, 0, 1, 0.5]]}");
  rf_tf *tf = parse_ok(p);
  assert_int_equal(rf_tf_range_is_set(tf), 0);
  assert_int_equal(rf_tf_prepare(tf, 1.0), RF_OK);
  assert_float_equal(rf_tf_table(tf)[0], 1.0, 0);
  assert_float_equal(rf_tf_table(tf)[4 * (N - 1) + 2], 1.0, 0);
  assert_float_equal(rf_tf_table(tf)[4 * (N - 1) + 3], 0.5, 0);
  rf_tf_close(&tf);
}

static void test_json_bad(void **state) {
  (void)state;
  static const rft_bad_text cases[] = {
      {"{\"points\": [[0,0,0,0,0]", RF_EFORMAT, "bad.json:"},
      {"[1, 2]", RF_EFORMAT, "not a JSON object"},
      {"{}", RF_EFORMAT, "\"points\""},
      {"{\"points\": []}", RF_EFORMAT, "\"points\""},
      {"{\"points\": 3}", RF_EFORMAT, "\"points\""},
      {"{\"points\": [[0,0,0,0]]}", RF_EFORMAT, "points[0]"},
      {"{\"points\": [[0,0,0,0,0], [0.5,0,0,0,\"x\"]]}", RF_ERANGE, "points[1][4]"},
      {"{\"points\": [[0,0,0,0,1.5]]}", RF_ERANGE, "points[0][4]"},
      {"{\"points\": [[-0.1,0,0,0,0]]}", RF_ERANGE, "points[0][0]"},
      {"{\"points\": [[0.5,0,0,0,0], [0.5,1,1,1,1]]}", RF_EFORMAT, "strictly increasing"},
      {"{\"points\": [[0.5,0,0,0,0], [0.4,1,1,1,1]]}", RF_EFORMAT, "strictly increasing"},
      {"{\"points\": [[0,0,0,0,0]], \"range\": [1, 1]}", RF_ERANGE, "\"range\""},
      {"{\"points\": [[0,0,0,0,0]], \"range\": [1]}", RF_ERANGE, "\"range\""},
      {"{\"points\": [[0,0,0,0,0]], \"range\": [0, 1e-300]}", RF_ERANGE, "\"range\""},
      {"{\"points\": [[0,0,0,0,0]], \"colour\": 1}", RF_EFORMAT, "unknown key \"colour\""},
      {"{\"points\": [[0,0,0,0,0]], \"points\": [[0,0,0,0,0]]}", RF_EFORMAT, "bad.json:"},
  };
  for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
    const char *p = rft_write_text("bad.json", cases[i].text);
    expect_bad(p, cases[i].want, cases[i].word);
  }
  char missing[600];
  snprintf(missing, sizeof missing, "file:%s/missing.json", rft_dir);
  expect_bad(missing, RF_ENOENT, "missing.json");
}

/* The tests leave only these files. */
static int teardown(void **state) {
  const char *names[] = {"ok.json", "norange.json", "bad.json"};
  for (int i = 0; i < 3; i++) unlink(rft_path(names[i]));
  return rft_teardown_empty(state);
}

/* A FIFO or a directory named as a tf file is refused at once: opening a
 * FIFO would wait for a writer forever. */
static void test_json_not_regular(void **state) {
  (void)state;
  char dir[] = "/tmp/rf-tf-fifo-XXXXXX", fifo[64], spec[80], e[256] = "";
  assert_non_null(mkdtemp(dir));
  snprintf(fifo, sizeof fifo, "%s/tf.json", dir);
  assert_int_equal(mkfifo(fifo, 0600), 0);
  rf_tf *tf = NULL;
  snprintf(spec, sizeof spec, "file:%s", fifo);
  assert_int_equal(rf_tf_parse(spec, &tf, e, sizeof e), RF_EIO);
  assert_null(tf);
  assert_non_null(strstr(e, "not a regular file"));
  snprintf(spec, sizeof spec, "file:%s", dir);
  assert_int_equal(rf_tf_parse(spec, &tf, e, sizeof e), RF_EIO);
  unlink(fifo);
  rmdir(dir);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_ramp_table), cmocka_unit_test(test_ramp_edges),
      cmocka_unit_test(test_ramp_bad),   cmocka_unit_test(test_prepare),
      cmocka_unit_test(test_range),      cmocka_unit_test(test_presets),
      cmocka_unit_test(test_empty_exact), cmocka_unit_test(test_json_file),
      cmocka_unit_test(test_json_bad),   cmocka_unit_test(test_json_not_regular),
  };
  return cmocka_run_group_tests(tests, rft_setup, teardown);
}
