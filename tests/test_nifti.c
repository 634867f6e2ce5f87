/* NIfTI-1 reader: files written here the way nibabel writes them (348-byte
 * header, 4 extension bytes, vox_offset 352), in both byte orders, plain and
 * through zlib's gz API, for every supported datatype, 2-D to 4-D, with
 * scl_slope/scl_inter, and as .hdr/.img pairs; each must read as exactly the
 * same voxels given raw. Then every bad header field, truncation, and random
 * mutations. */
#include "formats_util.h"

typedef struct nii {
  int big, code, bitpix, ndim;
  int dim[7];
  float pixdim[3], slope, inter, vox_offset;
  const char *magic;
  int32_t sizeof_hdr;
} nii;

static nii nii_default(int code, int bitpix) {
  nii n = {0, code, bitpix, 3, {5, 4, 3, 1, 1, 1, 1}, {0.5f, 0.75f, 2.0f}, 0, 0, 352, "n+1", 348};
  return n;
}

static void put16(unsigned char *p, int v, int big) { fu_put(p, RF__ST_S16, v, big); }

/* The 352 bytes before the voxels: header and an empty extension flag. */
static void nii_header(unsigned char h[352], const nii *o) {
  memset(h, 0, 352);
  fu_put(h, RF__ST_S32, o->sizeof_hdr, o->big);
  put16(h + 40, o->ndim, o->big);
  for (int i = 0; i < 7; i++) put16(h + 42 + 2 * i, o->dim[i], o->big);
  put16(h + 70, o->code, o->big);
  put16(h + 72, o->bitpix, o->big);
  fu_put(h + 76, RF__ST_F32, -1.0, o->big); /* qfac */
  for (int i = 0; i < 3; i++) fu_put(h + 80 + 4 * i, RF__ST_F32, o->pixdim[i], o->big);
  fu_put(h + 108, RF__ST_F32, o->vox_offset, o->big);
  fu_put(h + 112, RF__ST_F32, o->slope, o->big);
  fu_put(h + 116, RF__ST_F32, o->inter, o->big);
  h[123] = 10; /* xyzt_units: mm, s (ignored) */
  memcpy(h + 344, o->magic, 4);
}

static void nii_write(const char *path, const nii *o, const void *data, size_t n, int gz) {
  unsigned char h[352];
  nii_header(h, o);
  (gz ? fu_write_gz : rft_write)(path, h, 352, data, n);
}

static const struct {
  int code, bits;
  rf__stype t;
} types[] = {{2, 8, RF__ST_U8},     {256, 8, RF__ST_S8},   {512, 16, RF__ST_U16},
             {4, 16, RF__ST_S16},   {768, 32, RF__ST_U32}, {8, 32, RF__ST_S32},
             {16, 32, RF__ST_F32},  {64, 64, RF__ST_F64}};
#define NTYPES (sizeof types / sizeof types[0])

/* The volume values expected from stored values v of type t. */
static void expected(rf__stype t, const double *v, size_t n, double *e, int scaled, float slope,
                     float inter) {
  for (size_t i = 0; i < n; i++) {
    double x = scaled ? v[i] * (double)slope + (double)inter : v[i];
    e[i] = scaled || fu_dtype(t) == RF_DTYPE_FLOAT32 ? (double)(float)x : x;
  }
}

static void check_against_raw(const char *path, const nii *o, rf__stype t, const double *e) {
  int64_t dims[3] = {o->dim[0], o->ndim > 1 ? o->dim[1] : 1, o->ndim > 2 ? o->dim[2] : 1};
  double sp[3] = {o->pixdim[0], o->ndim > 1 ? o->pixdim[1] : 1, o->ndim > 2 ? o->pixdim[2] : 1};
  rf_dtype d = o->slope != 0 && !(o->slope == 1 && o->inter == 0) ? RF_DTYPE_FLOAT32 : fu_dtype(t);
  rf_volume *v = rft_read_ok(path, NULL), *r = fu_raw_ref(dims, sp, d, e);
  fu_same_volume(v, r);
  rf_volume_close(&v);
  rf_volume_close(&r);
}

/* Every datatype x both byte orders x .nii / .nii.gz. */
static void test_types_orders_gzip(void **state) {
  (void)state;
  double v[60], e[60];
  for (size_t i = 0; i < NTYPES; i++)
    for (int big = 0; big < 2; big++)
      for (int gz = 0; gz < 2; gz++) {
        nii o = nii_default(types[i].code, types[i].bits);
        o.big = big;
        fu_values(types[i].t, 60, v);
        expected(types[i].t, v, 60, e, 0, 0, 0);
        unsigned char *b = fu_encode(types[i].t, v, 60, big);
        const char *p = rft_path(gz ? "t.nii.gz" : "t.nii");
        nii_write(p, &o, b, 60 * rf__stype_size(types[i].t), gz);
        check_against_raw(p, &o, types[i].t, e);
        free(b);
      }
}

/* 4-D: the first volume; 2-D and 1-D: z (and y) of 1; unused pixdims may be 0. */
static void test_dimensions(void **state) {
  (void)state;
  double v[120], e[120];
  nii o = nii_default(4, 16);
  o.ndim = 4, o.dim[3] = 2;
  fu_values(RF__ST_S16, 120, v);
  expected(RF__ST_S16, v, 60, e, 0, 0, 0);
  unsigned char *b = fu_encode(RF__ST_S16, v, 120, 1);
  o.big = 1;
  nii_write(rft_path("4d.nii.gz"), &o, b, 240, 1);
  check_against_raw(rft_path("4d.nii.gz"), &o, RF__ST_S16, e);
  nii_write(rft_path("4d.nii"), &o, b, 120, 0); /* only the first volume is needed */
  check_against_raw(rft_path("4d.nii"), &o, RF__ST_S16, e);
  o = nii_default(4, 16);
  o.ndim = 2, o.dim[2] = 7, o.pixdim[2] = 0; /* beyond dim[0]: ignored */
  expected(RF__ST_S16, v, 20, e, 0, 0, 0);
  nii_write(rft_path("2d.nii"), &o, b, 40, 0);
  rf_volume *r = rft_read_ok(rft_path("2d.nii"), NULL);
  assert_int_equal(rf_volume_get_info(r)->dims[2], 1);
  assert_true(rf_volume_get_info(r)->spacing[2] == 1.0);
  rf_volume_close(&r);
  free(b);
}

/* scl_slope/scl_inter: float32 value*slope+inter; no scaling for slope 0,
 * NaN or the pair (1, 0). */
static void test_scaling(void **state) {
  (void)state;
  static const float cases[][2] = {{2.0f, -5.0f}, {0.1f, 0.0f}, {1.0f, 3.0f}, {-1.5f, 1e4f},
                                   {0.0f, 7.0f},  {1.0f, 0.0f}, {NAN, 2.0f}};
  double v[60], e[60];
  for (size_t c = 0; c < sizeof cases / sizeof cases[0]; c++) {
    for (size_t i = 0; i < 3; i++) { /* uint8, int8, uint16 */
      nii o = nii_default(types[i].code, types[i].bits);
      float slope = cases[c][0], inter = cases[c][1];
      int scaled = slope != 0 && !isnan(slope) && !(slope == 1 && inter == 0);
      o.slope = isnan(slope) ? 0 : slope; /* NaN is checked below */
      o.inter = inter;
      fu_values(types[i].t, 60, v);
      expected(types[i].t, v, 60, e, scaled, slope, inter);
      unsigned char *b = fu_encode(types[i].t, v, 60, 0);
      nii_write(rft_path("s.nii"), &o, b, 60 * rf__stype_size(types[i].t), 0);
      if (isnan(slope)) { /* write a NaN slope by hand */
        unsigned char h[352];
        o.slope = NAN;
        nii_header(h, &o);
        rft_write(rft_path("s.nii"), h, 352, b, 60 * rf__stype_size(types[i].t));
        o.slope = 0;
      }
      check_against_raw(rft_path("s.nii"), &o, types[i].t, e);
      free(b);
    }
  }
}

/* ni1: header in .hdr, voxels in .img (vox_offset counts in the .img). */
static void test_pair(void **state) {
  (void)state;
  double v[60], e[60];
  nii o = nii_default(16, 32);
  unsigned char h[352];
  o.magic = "ni1", o.vox_offset = 0, o.big = 1;
  fu_values(RF__ST_F32, 60, v);
  expected(RF__ST_F32, v, 60, e, 0, 0, 0);
  unsigned char *b = fu_encode(RF__ST_F32, v, 60, 1);
  nii_header(h, &o);
  rft_write(rft_path("p.hdr"), h, 348, NULL, 0);
  rft_write(rft_path("p.img"), b, 240, NULL, 0);
  check_against_raw(rft_path("p.hdr"), &o, RF__ST_F32, e);
  fu_write_gz(rft_path("q.hdr.gz"), h, 348, NULL, 0);
  fu_write_gz(rft_path("q.img.gz"), b, 240, NULL, 0);
  check_against_raw(rft_path("q.hdr.gz"), &o, RF__ST_F32, e);
  rft_write(rft_path("lonely.hdr"), h, 348, NULL, 0);
  rft_read_fails(rft_path("lonely.hdr"), NULL, RF_ENOENT, "lonely.img");
  free(b);
}

typedef struct bad {
  const char *name;
  void (*edit)(nii *o);
  rf_status want;
  const char *word;
} bad;

static void e_size(nii *o) { o->sizeof_hdr = 349; }
static void e_v2(nii *o) { o->sizeof_hdr = 540; }
static void e_magic(nii *o) { o->magic = "n+2"; }
static void e_ndim0(nii *o) { o->ndim = 0; }
static void e_ndim8(nii *o) { o->ndim = 8; }
static void e_dim0(nii *o) { o->dim[0] = 0; }
static void e_dimneg(nii *o) { o->dim[2] = -4; }
static void e_complex(nii *o) { o->code = 32, o->bitpix = 64; }
static void e_rgb(nii *o) { o->code = 128, o->bitpix = 24; }
static void e_int64(nii *o) { o->code = 1024, o->bitpix = 64; }
static void e_code(nii *o) { o->code = 9999; }
static void e_bitpix(nii *o) { o->bitpix = 16; }
static void e_pix0(nii *o) { o->pixdim[0] = 0; }
static void e_pixneg(nii *o) { o->pixdim[1] = -1; }
static void e_pixnan(nii *o) { o->pixdim[2] = NAN; }
static void e_pixinf(nii *o) { o->pixdim[2] = INFINITY; }
static void e_off_low(nii *o) { o->vox_offset = 100; }
static void e_off_frac(nii *o) { o->vox_offset = 352.5f; }
static void e_off_nan(nii *o) { o->vox_offset = NAN; }
static void e_off_big(nii *o) { o->vox_offset = 1e9f; }
static void e_slope_inf(nii *o) { o->slope = INFINITY; }
static void e_inter_nan(nii *o) { o->slope = 2, o->inter = NAN; }
static void e_huge(nii *o) { o->dim[0] = o->dim[1] = o->dim[2] = 32767; }
static void e_vhuge(nii *o) { o->ndim = 4, o->dim[0] = o->dim[1] = o->dim[2] = 30000, o->dim[3] = 2; }

static void test_bad_fields(void **state) {
  (void)state;
  static const bad cases[] = {
      {"size.nii", e_size, RF_EFORMAT, "sizeof_hdr"},
      {"v2.nii", e_v2, RF_EVERSION, "NIfTI-2"},
      {"magic.nii", e_magic, RF_EFORMAT, "magic"},
      {"ndim0.nii", e_ndim0, RF_EFORMAT, "dim[0] is 0"},
      {"ndim8.nii", e_ndim8, RF_EFORMAT, "dim[0] is 8"},
      {"dim0.nii", e_dim0, RF_ERANGE, "dim[1] is 0"},
      {"dimneg.nii", e_dimneg, RF_ERANGE, "dim[3] is -4"},
      {"complex.nii", e_complex, RF_EDTYPE, "complex64"},
      {"rgb.nii", e_rgb, RF_EDTYPE, "rgb24"},
      {"int64.nii", e_int64, RF_EDTYPE, "int64"},
      {"code.nii", e_code, RF_EDTYPE, "datatype 9999"},
      {"bitpix.nii", e_bitpix, RF_EFORMAT, "bitpix is 16"},
      {"pix0.nii", e_pix0, RF_ERANGE, "spacing 0 (pixdim[1]) is not a number in [1e-06, 1000000]"},
      {"pixneg.nii", e_pixneg, RF_ERANGE, "spacing -1 (pixdim[2]) is not a number in [1e-06, 1000000]"},
      {"pixnan.nii", e_pixnan, RF_ERANGE, "pixdim[3]"},
      {"pixinf.nii", e_pixinf, RF_ERANGE, "pixdim[3]"},
      {"offlow.nii", e_off_low, RF_EFORMAT, "vox_offset is 100"},
      {"offfrac.nii", e_off_frac, RF_EFORMAT, "vox_offset is 352.5"},
      {"offnan.nii", e_off_nan, RF_EFORMAT, "vox_offset"},
      {"offbig.nii", e_off_big, RF_ETRUNC, "vox_offset"},
      {"slope.nii", e_slope_inf, RF_ERANGE, "scl_slope"},
      {"inter.nii", e_inter_nan, RF_ERANGE, "scl_inter"},
      {"huge.nii", e_huge, RF_ETRUNC, "file is"},
      {"huge.nii.gz", e_huge, RF_ETRUNC, "cannot hold"},
      {"vhuge.nii.gz", e_vhuge, RF_ETRUNC, "cannot hold"},
  };
  unsigned char data[480] = {0};
  for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
    nii o = nii_default(2, 8);
    cases[i].edit(&o);
    const char *p = rft_path(cases[i].name);
    nii_write(p, &o, data, sizeof data, rf__has_ext(p, ".gz"));
    rft_read_fails(p, NULL, cases[i].want, cases[i].word);
    o.big = 1; /* the same check in the other byte order */
    nii_write(p, &o, data, sizeof data, rf__has_ext(p, ".gz"));
    rft_read_fails(p, NULL, cases[i].want, cases[i].word);
  }
}

static void test_bad_data(void **state) {
  (void)state;
  unsigned char h[352], data[240];
  nii o = nii_default(16, 32);
  double v[60];
  fu_values(RF__ST_F32, 60, v);
  nii_header(h, &o);
  rft_write(rft_path("short.nii"), h, 352, data, 239);
  rft_read_fails(rft_path("short.nii"), NULL, RF_ETRUNC, "file is 591 bytes");
  rft_write(rft_path("hdr.nii"), h, 200, NULL, 0);
  rft_read_fails(rft_path("hdr.nii"), NULL, RF_ETRUNC, "after 200 of the 348 header bytes");
  rft_write(rft_path("empty.nii"), "", 0, NULL, 0);
  rft_read_fails(rft_path("empty.nii"), NULL, RF_EFORMAT, "after 0 of the 348");
  fu_write_gz(rft_path("short.nii.gz"), h, 352, data, 100);
  rft_read_fails(rft_path("short.nii.gz"), NULL, RF_ETRUNC, "gzip data ends after 100 of 240 bytes");
  /* gzip cut short, and a broken CRC */
  fu_write_gz(rft_path("ok.nii.gz"), h, 352, data, 240);
  FILE *f = fopen(rft_path("ok.nii.gz"), "rb");
  unsigned char gz[2048];
  size_t n = fread(gz, 1, sizeof gz, f);
  fclose(f);
  rft_write(rft_path("cut.nii.gz"), gz, n - 6, NULL, 0);
  rft_read_fails(rft_path("cut.nii.gz"), NULL, RF_ETRUNC, "gzip");
  gz[n - 6] ^= 0x40;
  rft_write(rft_path("crc.nii.gz"), gz, n, NULL, 0);
  rft_read_fails(rft_path("crc.nii.gz"), NULL, RF_ECORRUPT, "corrupt gzip");
  /* a float64 beyond float32 */
  o = nii_default(64, 64);
  double big[60] = {0};
  big[17] = 1e300;
  unsigned char *b = fu_encode(RF__ST_F64, big, 60, 0);
  nii_write(rft_path("f64.nii"), &o, b, 480, 0);
  rft_read_fails(rft_path("f64.nii"), NULL, RF_ERANGE, "voxel 17 value 1e+300 is outside the float32 range");
  free(b);
  /* scaling that overflows float32 */
  o = nii_default(2, 8);
  o.slope = 3e38f;
  memset(data, 200, sizeof data);
  nii_write(rft_path("sover.nii"), &o, data, 60, 0);
  rft_read_fails(rft_path("sover.nii"), NULL, RF_ERANGE, "outside the float32 range");
}

static void test_mutations(void **state) {
  (void)state;
  unsigned char file[352 + 120];
  double v[60];
  nii o = nii_default(4, 16);
  o.big = 1, o.slope = 2;
  fu_values(RF__ST_S16, 60, v);
  unsigned char *b = fu_encode(RF__ST_S16, v, 60, 1);
  nii_header(file, &o);
  memcpy(file + 352, b, 120);
  free(b);
  fu_mutations("m.nii", file, sizeof file, 1, 1500);
  fu_write_gz(rft_path("m.nii.gz"), file, sizeof file, NULL, 0);
  FILE *f = fopen(rft_path("m.nii.gz"), "rb");
  unsigned char gz[2048];
  size_t n = fread(gz, 1, sizeof gz, f);
  fclose(f);
  fu_mutations("mz.nii.gz", gz, n, 1, 1500);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_types_orders_gzip), cmocka_unit_test(test_dimensions),
      cmocka_unit_test(test_scaling),           cmocka_unit_test(test_pair),
      cmocka_unit_test(test_bad_fields),        cmocka_unit_test(test_bad_data),
      cmocka_unit_test(test_mutations),
  };
  return cmocka_run_group_tests(tests, rft_setup, rft_teardown);
}
