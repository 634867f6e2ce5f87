/* One volume, every way in: raw (with hints), NIfTI-1 (big-endian, gzip,
 * 4-D), MetaImage (.mha, MSB), NRRD ascii, and a float64 NIfTI of a float32
 * volume. Each must read as the same voxels and render, through the
 * reference ray caster and through the shm provider, to bit-identical
 * images. */
#include "formats_util.h"
#include "rf_test_util.h"

#define NX 24
#define NY 20
#define NZ 18
#define NV (NX * NY * NZ)

static rf_volume *raw_of(const rf_volume *src, double *vals) {
  const rf_volume_info *in = rf_volume_get_info(src);
  for (size_t i = 0; i < NV; i++) vals[i] = rf_volume_value(src, i % NX, i / NX % NY, i / (NX * NY));
  return fu_raw_ref(in->dims, in->spacing, in->dtype, vals);
}

static void write_nifti(const char *path, const rf_volume_info *in, rf__stype t, int code,
                        int bits, const double *vals, int gz) {
  unsigned char h[352] = {0};
  size_t w = rf__stype_size(t);
  fu_put(h, RF__ST_S32, 348, 1);
  static const int dim[] = {4, NX, NY, NZ, 2, 1, 1, 1};
  for (int i = 0; i < 8; i++) fu_put(h + 40 + 2 * i, RF__ST_S16, dim[i], 1);
  fu_put(h + 70, RF__ST_S16, code, 1);
  fu_put(h + 72, RF__ST_S16, bits, 1);
  for (int i = 0; i < 3; i++) fu_put(h + 80 + 4 * i, RF__ST_F32, in->spacing[i], 1);
  fu_put(h + 108, RF__ST_F32, 352, 1);
  memcpy(h + 344, "n+1", 4);
  unsigned char *b = malloc(2 * NV * w);
  assert_non_null(b);
  for (size_t i = 0; i < 2 * NV; i++) fu_put(b + i * w, t, i < NV ? vals[i] : 1.0, 1);
  (gz ? fu_write_gz : rft_write)(path, h, 352, b, 2 * NV * w);
  free(b);
}

static void write_mha(const char *path, const rf_volume_info *in, const double *vals) {
  char h[512];
  snprintf(h, sizeof h, "ObjectType = Image\nNDims = 3\nBinaryData = True\n"
           "BinaryDataByteOrderMSB = True\nCompressedData = False\n"
           "ElementSpacing = %.17g %.17g %.17g\nDimSize = %d %d %d\nElementType = MET_SHORT\n"
           "ElementDataFile = LOCAL\n", in->spacing[0], in->spacing[1], in->spacing[2], NX, NY, NZ);
  unsigned char *b = fu_encode(RF__ST_S16, vals, NV, 1);
  rft_write(path, h, strlen(h), b, 2 * NV);
  free(b);
}

static void write_ascii(const char *path, const rf_volume_info *in, const double *vals) {
  char h[512], *t = malloc(NV * 8 + 1), *p = t;
  assert_non_null(t);
  snprintf(h, sizeof h, "NRRD0004\ntype: short\ndimension: 3\nsizes: %d %d %d\n"
           "spacings: %.17g %.17g %.17g\nencoding: ascii\n\n", NX, NY, NZ, in->spacing[0],
           in->spacing[1], in->spacing[2]);
  for (size_t i = 0; i < NV; i++) p += sprintf(p, "%d%c", (int)vals[i], (i + 1) % NX ? ' ' : '\n');
  rft_write(path, h, strlen(h), t, (size_t)(p - t));
  free(t);
}

static void settings(rf_render_settings *s, rf_tf **tf, const rf_volume *v) {
  double lo, hi;
  rf_volume_minmax(v, &lo, &hi);
  assert_int_equal(rf_tf_parse("ramp:0.2,0.9,0.7", tf, NULL, 0), RF_OK);
  assert_int_equal(rf_tf_set_range(*tf, lo, hi), RF_OK);
  assert_int_equal(rf_tf_prepare(*tf, 0.5), RF_OK);
  rf_render_settings_default(s);
  s->tf = *tf;
  s->width = 48, s->height = 40, s->frames = 2, s->rotate = 25;
  s->step = 0.5, s->cache_cells = 3, s->workers = 3, s->stripe = 4;
  s->shading = 1;
}

static rf_image *render_ref(const rf_render_settings *s, const rf_volume *v) {
  rf_image *img = NULL;
  assert_int_equal(rf_image_create(&img, s->width, s->height, s->frames), RF_OK);
  assert_int_equal(rf_render_reference(s, v, img), RF_OK);
  return img;
}

/* Read path, check it against the raw volume, render it both ways. */
static void same_render(const char *path, const rf_volume *raw, const rf_image *want,
                        const rf_render_settings *s) {
  rf_volume *v = rft_read_ok(path, NULL);
  rf_image *a = NULL, *b = NULL;
  fu_same_volume(v, raw);
  a = render_ref(s, v);
  assert_true(rft_same_image(a, want));
  assert_int_equal(rft_render_shm(v, s, 5, &b, NULL, NULL), RF_OK);
  assert_true(rft_same_image(b, want));
  rf_image_close(&a);
  rf_image_close(&b);
  rf_volume_close(&v);
}

static void run(rf_dtype dt) {
  rf_volume *src = rft_volume(NX, NY, NZ, dt, 1.0), *raw;
  double *vals = malloc(NV * sizeof *vals);
  rf_render_settings s;
  rf_tf *tf = NULL;
  assert_non_null(src);
  assert_non_null(vals);
  raw = raw_of(src, vals);
  fu_same_volume(raw, src);
  settings(&s, &tf, raw);
  rf_image *want = render_ref(&s, raw);
  assert_true(rft_coverage(want) > 0.05 * s.width * s.height * s.frames);
  const rf_volume_info *in = rf_volume_get_info(raw);
  if (dt == RF_DTYPE_INT16) {
    write_nifti(rft_path("r.nii.gz"), in, RF__ST_S16, 4, 16, vals, 1);
    same_render(rft_path("r.nii.gz"), raw, want, &s);
    write_mha(rft_path("r.mha"), in, vals);
    same_render(rft_path("r.mha"), raw, want, &s);
    write_ascii(rft_path("r.nrrd"), in, vals);
    same_render(rft_path("r.nrrd"), raw, want, &s);
  } else {
    write_nifti(rft_path("r64.nii"), in, RF__ST_F64, 64, 64, vals, 0);
    same_render(rft_path("r64.nii"), raw, want, &s);
  }
  rf_image_close(&want);
  rf_tf_close(&tf);
  rf_volume_close(&raw);
  rf_volume_close(&src);
  free(vals);
}

static void test_int16_everywhere(void **state) {
  (void)state;
  run(RF_DTYPE_INT16);
}

static void test_float64_nifti(void **state) {
  (void)state;
  run(RF_DTYPE_FLOAT32);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_int16_everywhere),
      cmocka_unit_test(test_float64_nifti),
  };
  return cmocka_run_group_tests(tests, rft_setup, rft_teardown);
}
