/* ParaView preset import: the table over the preset's own range, RGB / Step /
 * HSV (with and without wrap) / Lab / Diverging colours, vtkPiecewiseFunction
 * opacity with midpoint and sharpness, the default opacity ramp, picking a
 * preset by name, and one error line per bad field. Also the preset list. */
#define _GNU_SOURCE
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

#define RFT_TAG "pv"
#include "rf_test_util.h"

#include "rayfront/rayfront.h"

/* Parse spec, prepare for dt = 1 (alpha almost unchanged), give the table. */
static const float *load(const char *spec, rf_tf **tf) {
  char err[512] = "";
  rf_status s = rf_tf_parse(spec, tf, err, sizeof err);
  if (s != RF_OK) print_error("%s: %s\n", spec, err);
  assert_int_equal(s, RF_OK);
  assert_int_equal(rf_tf_prepare(*tf, 1.0), RF_OK);
  return rf_tf_table(*tf);
}

static void near(double a, double b, double tol) {
  if (fabs(a - b) > tol) print_error("%.9g != %.9g\n", a, b);
  assert_true(fabs(a - b) <= tol);
}

/* Entry i sits at x = lo + (hi - lo) * i / 1023. */
static void test_rgb_linear_and_range(void **state) {
  (void)state;
  rf_tf *tf = NULL;
  const float *t = load(rft_write_text("a.json", "[{\"Name\": \"a\", \"ColorSpace\": \"RGB\", "
                                       "\"RGBPoints\": [-1023, 0, 0, 0, 1023, 1, 0.5, 0.25],"
                                       "\"Points\": [-1023, 0, 0.5, 0, 1023, 0.8, 0.5, 0],"
                                       "\"NanColor\": [1, 1, 0], \"Creator\": \"test\"}]"),
                        &tf);
  double lo, hi;
  rf_tf_get_range(tf, &lo, &hi);
  assert_true(lo == -1023 && hi == 1023 && rf_tf_range_is_set(tf));
  for (int i = 0; i < RF_TF_TABLE; i += 31) {
    double s = i / 1023.0;
    near(t[4 * i], s, 1e-6);
    near(t[4 * i + 1], 0.5 * s, 1e-6);
    near(t[4 * i + 2], 0.25 * s, 1e-6);
    near(t[4 * i + 3], 0.8 * s, 1e-6);
  }
  assert_true(t[3] == 0.0f); /* zero opacity stays exactly zero */
  rf_tf_close(&tf);
}

/* Opacity: the range is the union of both arrays; midpoint 0.25 puts the
 * half-way value at a quarter; sharpness 1 is a step; no Points: a ramp. */
static void test_opacity_shapes(void **state) {
  (void)state;
  rf_tf *tf = NULL;
  const float *t = load(rft_write_text("o.json", "[{\"RGBPoints\": [0, 1, 1, 1, 1, 1, 1, 1],"
                                       "\"Points\": [0, 0, 0.25, 0, 1023, 1, 0.5, 1, "
                                       "2046, 0, 0.5, 1]}]"),
                        &tf);
  double lo, hi;
  rf_tf_get_range(tf, &lo, &hi);
  assert_true(lo == 0 && hi == 2046);
  near(t[4 * 128 + 3], 0.5, 1e-3);        /* x = 256: about a quarter of the first segment */
  near(t[4 * 64 + 3], 0.25, 1e-3);        /* x = 128: about half-way to the midpoint */
  near(t[4 * 767 + 3], 1.0, 1e-6);        /* x = 1533.5: still 1 before the step's middle */
  assert_true(t[4 * 768 + 3] == 0.0f);    /* x = 1535.5: past it, exactly 0 */
  near(t[4 * 1000], 1.0, 1e-6);            /* colour constant past the last RGB point */
  rf_tf_close(&tf);
  t = load(rft_write_text("r.json", "{\"Name\": \"solo\", \"RGBPoints\": [10, 0, 1, 0, 20, 0, 1, 0]}"), &tf);
  for (int i = 0; i < RF_TF_TABLE; i += 100) near(t[4 * i + 3], i / 1023.0, 1e-6);
  rf_tf_close(&tf);
  /* sharpness 0.5: a smooth curve through the ends, inside [y1, y2] */
  t = load(rft_write_text("h.json", "[{\"RGBPoints\": [0, 1, 1, 1], \"Points\": [0, 0.2, 0.5, 0.5, "
                          "1, 0.6, 0.5, 0]}]"), &tf);
  near(t[3], 0.2, 1e-6);
  near(t[4 * 1023 + 3], 0.6, 1e-6);
  near(t[4 * 511 + 3], 0.4, 0.01);
  for (int i = 0; i < RF_TF_TABLE; i++) assert_true(t[4 * i + 3] >= 0.2f - 1e-6f && t[4 * i + 3] <= 0.6f + 1e-6f);
  rf_tf_close(&tf);
}

static void test_colour_spaces(void **state) {
  (void)state;
  rf_tf *tf = NULL;
  const char *rb = "\"RGBPoints\": [0, 1, 0, 0, 1, 0, 0, 1]";
  char text[512];
  /* Step: the left point's colour up to the next point */
  snprintf(text, sizeof text, "[{\"ColorSpace\": \"Step\", %s}]", rb);
  const float *t = load(rft_write_text("s.json", text), &tf);
  near(t[4 * 1022], 1, 0), near(t[4 * 1022 + 2], 0, 0), near(t[4 * 1023 + 2], 1, 0);
  rf_tf_close(&tf);
  /* HSV red -> blue: the short way round passes magenta, without wrap green */
  snprintf(text, sizeof text, "[{\"ColorSpace\": \"HSV\", %s}]", rb);
  t = load(rft_write_text("hsv.json", text), &tf);
  near(t[4 * 511] + t[4 * 512], 2 * 1.0, 0.02), near(t[4 * 511 + 1], 0, 1e-6);
  near(t[4 * 511 + 2] + t[4 * 512 + 2], 2 * 1.0, 0.02);
  rf_tf_close(&tf);
  snprintf(text, sizeof text, "[{\"ColorSpace\": \"HSV\", \"HSVWrap\": 0, %s}]", rb);
  t = load(rft_write_text("hsv0.json", text), &tf);
  near(t[4 * 511 + 1] + t[4 * 512 + 1], 2.0, 0.02), near(t[4 * 511], 0, 0.01);
  rf_tf_close(&tf);
  /* Lab black -> white: L* = 50 half way, sRGB 0.4663 */
  t = load(rft_write_text("lab.json", "[{\"ColorSpace\": \"Lab\", \"RGBPoints\": [0, 0, 0, 0, 1, 1, 1, 1]}]"), &tf);
  near((t[4 * 511] + t[4 * 512]) / 2, 0.4663, 0.002);
  near(t[4 * 1023], 1, 1e-4), near(t[0], 0, 1e-6);
  rf_tf_close(&tf);
  /* ParaView's "Cool to Warm": the ends and the grey middle come back */
  t = load(rft_write_text("ctw.json",
                "[{\"ColorSpace\": \"Diverging\", \"Name\": \"Cool to Warm\", \"RGBPoints\": "
                "[0, 0.23137254902, 0.298039215686, 0.752941176471, 0.5, 0.865, 0.865, 0.865, "
                "1, 0.705882352941, 0.0156862745098, 0.149019607843]}]"), &tf);
  near(t[0], 0.23137254902, 1e-3), near(t[2], 0.752941176471, 1e-3);
  near(t[4 * 1023], 0.705882352941, 1e-3), near(t[4 * 1023 + 1], 0.0156862745098, 2e-3);
  for (int i = 1; i < RF_TF_TABLE; i++) /* smooth: no jumps between entries */
    for (int c = 0; c < 3; c++) assert_true(fabsf(t[4 * i + c] - t[4 * i - 4 + c]) < 0.01f);
  rf_tf_close(&tf);
}

static void test_pick_by_name(void **state) {
  (void)state;
  rf_tf *tf = NULL;
  char spec[600], err[512];
  const char *p = rft_write_text("many.json", "[{\"Name\": \"Grey\", \"RGBPoints\": [0, 0.5, 0.5, 0.5]},"
                                    " {\"Name\": \"Red\", \"RGBPoints\": [0, 1, 0, 0, 4, 1, 0, 0]}]");
  const float *t = load(p, &tf);
  near(t[0], 0.5, 1e-6); /* the first preset; a single point: range [x, x + 1] */
  double lo, hi;
  rf_tf_get_range(tf, &lo, &hi);
  assert_true(lo == 0 && hi == 1);
  rf_tf_close(&tf);
  snprintf(spec, sizeof spec, "%s#Red", p);
  t = load(spec, &tf);
  near(t[0], 1, 0), near(t[1], 0, 0);
  rf_tf_close(&tf);
  snprintf(spec, sizeof spec, "file:%s#Red", p);
  t = load(spec, &tf);
  rf_tf_close(&tf);
  snprintf(spec, sizeof spec, "%s#Blue", p);
  assert_int_equal(rf_tf_parse(spec, &tf, err, sizeof err), RF_EINVAL);
  assert_non_null(strstr(err, "no preset named 'Blue'"));
  p = rft_write_text("own.json", "{\"points\": [[0, 0, 0, 0, 0], [1, 1, 1, 1, 1]]}");
  snprintf(spec, sizeof spec, "%s#x", p);
  assert_int_equal(rf_tf_parse(spec, &tf, err, sizeof err), RF_EINVAL);
  assert_non_null(strstr(err, "RayFront tf file"));
}

static const rft_bad_text bad_presets[] = {
    {"[]", RF_EFORMAT, "preset array is empty"},
    {"[3]", RF_EFORMAT, "preset 0 is not a JSON object"},
    {"[{\"Name\": \"x\"}]", RF_EFORMAT, "no \"RGBPoints\""},
    {"[{\"IndexedColors\": [1, 0, 0]}]", RF_ENOTSUP, "IndexedColors"},
    {"[{\"RGBPoints\": [0, 1, 1]}]", RF_EFORMAT, "4-tuples"},
    {"[{\"RGBPoints\": []}]", RF_EFORMAT, "4-tuples"},
    {"[{\"RGBPoints\": \"red\"}]", RF_EFORMAT, "4-tuples"},
    {"[{\"RGBPoints\": [0, 1, 1, 2]}]", RF_ERANGE, "RGBPoints[3] is 2"},
    {"[{\"RGBPoints\": [0, 1, 1, -0.5]}]", RF_ERANGE, "RGBPoints[3] is -0.5"},
    {"[{\"RGBPoints\": [0, 1, 1, \"x\"]}]", RF_EFORMAT, "RGBPoints[3] is not a finite"},
    {"[{\"RGBPoints\": [5, 1, 1, 1, 4, 1, 1, 1]}]", RF_EFORMAT, "RGBPoints[4]: x must not"},
    {"[{\"RGBPoints\": [0, 1, 1, 1], \"Points\": [0, 1.5, 0.5, 0]}]", RF_ERANGE, "Points[1] is 1.5"},
    {"[{\"RGBPoints\": [0, 1, 1, 1], \"Points\": [0, 1, 0.5]}]", RF_EFORMAT, "\"Points\""},
    {"[{\"RGBPoints\": [0, 1, 1, 1], \"ColorSpace\": \"XYZ\"}]", RF_EFORMAT, "ColorSpace 'XYZ'"},
    {"[{\"RGBPoints\": [0, 1, 1, 1], \"ColorSpace\": 3}]", RF_EFORMAT, "not a string"},
    {"[{\"RGBPoints\": [-1e300, 1, 1, 1, 1e300, 1, 1, 1]}]", RF_ERANGE, "does not fit"},
    {"[{\"RGBPoints\": [0, 1, 1, 1]", RF_EFORMAT, "1:"},
};

static void test_errors(void **state) {
  (void)state;
  for (size_t i = 0; i < sizeof bad_presets / sizeof bad_presets[0]; i++) {
    rf_tf *tf = (rf_tf *)(uintptr_t)1;
    char err[512] = "";
    rf_status s = rf_tf_parse(rft_write_text("bad.json", bad_presets[i].text), &tf, err, sizeof err);
    if (s != bad_presets[i].want || !strstr(err, bad_presets[i].word) || !strstr(err, "bad.json"))
      print_error("%s: got %s '%s', want %s with '%s'\n", bad_presets[i].text, rf_status_name(s), err,
                  rf_status_name(bad_presets[i].want), bad_presets[i].word);
    assert_int_equal(s, bad_presets[i].want);
    assert_null(tf);
    assert_non_null(strstr(err, bad_presets[i].word));
    assert_null(strchr(err, '\n'));
  }
}

static void test_preset_list(void **state) {
  (void)state;
  assert_int_equal(rf_tf_preset_count(), 3);
  for (size_t i = 0; i < rf_tf_preset_count(); i++) {
    rf_tf *tf = NULL;
    assert_non_null(rf_tf_preset_description(i));
    assert_int_equal(rf_tf_parse(rf_tf_preset_name(i), &tf, NULL, 0), RF_OK);
    rf_tf_close(&tf);
  }
  assert_string_equal(rf_tf_preset_name(0), "head");
  assert_null(rf_tf_preset_name(3));
  assert_null(rf_tf_preset_description(99));
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_rgb_linear_and_range), cmocka_unit_test(test_opacity_shapes),
      cmocka_unit_test(test_colour_spaces),        cmocka_unit_test(test_pick_by_name),
      cmocka_unit_test(test_errors),               cmocka_unit_test(test_preset_list),
  };
  return cmocka_run_group_tests(tests, rft_setup, rft_teardown);
}
