/* Tests of rf_volume_read: dispatch, the raw reader and the NRRD reader
 * (attached and detached headers, raw and gzip encodings, every type
 * spelling, byte order, spacing from spacings or space directions), and that
 * every bad input gets its own status and an error line naming the problem.
 * Files are written under a fresh mkdtemp directory that is removed after. */
#define _GNU_SOURCE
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
#include <zlib.h>

#include <cmocka.h>

#include "slabs_check.h"

#include "rayfront/rayfront.h"
#include "readers/readers.h"
#define RFT_TAG "readers"
#include "rf_test_util.h"

/* gzip-compress src (one member, zlib's deflate with a gzip wrapper). */
static unsigned char *gzip_bytes(const void *src, size_t n, size_t *out_n) {
  z_stream zs;
  memset(&zs, 0, sizeof zs);
  assert_int_equal(deflateInit2(&zs, 6, Z_DEFLATED, 15 + 16, 8, Z_DEFAULT_STRATEGY), Z_OK);
  size_t cap = deflateBound(&zs, (uLong)n) + 64;
  unsigned char *dst = malloc(cap);
  assert_non_null(dst);
  zs.next_in = (unsigned char *)src;
  zs.avail_in = (uInt)n;
  zs.next_out = dst;
  zs.avail_out = (uInt)cap;
  assert_int_equal(deflate(&zs, Z_FINISH), Z_STREAM_END);
  *out_n = cap - zs.avail_out;
  deflateEnd(&zs);
  return dst;
}

static void test_missing_and_not_regular(void **state) {
  (void)state;
  rft_read_fails(rft_path("nope.nrrd"), NULL, RF_ENOENT, "no such file");
  rft_read_fails(rft_path("nodir/x.nrrd"), NULL, RF_ENOENT, "no such file");
  rft_read_fails(rft_dir, NULL, RF_EIO, "not a regular file");
  rf_volume *v = NULL;
  assert_int_equal(rf_volume_read(NULL, NULL, &v, NULL, 0), RF_EINVAL);
  assert_int_equal(rf_volume_read(rft_path("x"), NULL, NULL, NULL, 0), RF_EINVAL);
}

static void test_raw_with_hints(void **state) {
  (void)state;
  uint16_t vals[4 * 3 * 2];
  unsigned char le[sizeof vals];
  for (int i = 0; i < 24; i++) {
    vals[i] = (uint16_t)(i * 2731 + 7);
    le[2 * i] = (unsigned char)(vals[i] & 0xff), le[2 * i + 1] = (unsigned char)(vals[i] >> 8);
  }
  rft_write(rft_path("v.raw"), le, sizeof le, NULL, 0);
  rf_read_hints h;
  rf_read_hints_default(&h);
  h.have_dims = 1, h.dims[0] = 4, h.dims[1] = 3, h.dims[2] = 2;
  h.have_dtype = 1, h.dtype = RF_DTYPE_UINT16;
  rf_volume *v = rft_read_ok(rft_path("v.raw"), &h);
  const rf_volume_info *in = rf_volume_get_info(v);
  assert_int_equal(in->dtype, RF_DTYPE_UINT16);
  assert_true(in->dims[0] == 4 && in->dims[1] == 3 && in->dims[2] == 2);
  assert_true(in->spacing[0] == 1 && in->spacing[1] == 1 && in->spacing[2] == 1);
  assert_memory_equal(rf_volume_cdata(v), vals, sizeof vals);
  assert_true(rf_volume_value(v, 3, 2, 1) == vals[23]);
  rf_volume_close(&v);

  h.have_spacing = 1, h.spacing[0] = 0.5, h.spacing[1] = 2, h.spacing[2] = 3;
  v = rft_read_ok(rft_path("v.raw"), &h);
  assert_true(rf_volume_get_info(v)->spacing[0] == 0.5 && rf_volume_get_info(v)->spacing[2] == 3);
  rf_volume_close(&v);
}

static void test_raw_errors(void **state) {
  (void)state;
  unsigned char buf[1001] = {0};
  rf_read_hints h;
  rf_read_hints_default(&h);
  rft_write(rft_path("short.raw"), buf, 999, NULL, 0);
  rft_write(rft_path("long.raw"), buf, 1001, NULL, 0);
  rft_read_fails(rft_path("short.raw"), NULL, RF_EINVAL, "dims and dtype");
  rft_read_fails(rft_path("short.raw"), &h, RF_EINVAL, "dims and dtype");
  h.have_dims = 1, h.dims[0] = h.dims[1] = h.dims[2] = 10;
  h.have_dtype = 1, h.dtype = RF_DTYPE_UINT8;
  rft_read_fails(rft_path("short.raw"), &h, RF_ETRUNC, "999 bytes");
  rft_read_fails(rft_path("short.raw"), &h, RF_ETRUNC, "needs 1000");
  rft_read_fails(rft_path("long.raw"), &h, RF_EFORMAT, "1001 bytes");
  rft_read_fails(rft_path("long.raw"), &h, RF_EFORMAT, "needs 1000");
  h.have_spacing = 1, h.spacing[0] = NAN;
  rft_read_fails(rft_path("short.raw"), &h, RF_ERANGE, "spacing");
  h.have_spacing = 0, h.dtype = (rf_dtype)77;
  rft_read_fails(rft_path("short.raw"), &h, RF_EDTYPE, "dtype");
  h.dtype = RF_DTYPE_UINT8, h.dims[0] = h.dims[1] = h.dims[2] = 4294967296LL;
  rft_read_fails(rft_path("short.raw"), &h, RF_EOVERFLOW, "overflow");
}

/* A 3x2x2 volume with voxel n = n*n+1, as type t; bytes in order big/little. */
static size_t make_voxels(rf_dtype t, int big, unsigned char *out, double *expect) {
  size_t w = rf_dtype_size(t);
  for (int n = 0; n < 12; n++) {
    unsigned char b[4] = {0};
    double x = t == RF_DTYPE_INT16     ? -(n * 1000 + 1)
               : t == RF_DTYPE_FLOAT32 ? n * 0.25 - 1
                                       : n * n + 1;
    if (t == RF_DTYPE_UINT8) b[0] = (unsigned char)x;
    if (t == RF_DTYPE_UINT16 || t == RF_DTYPE_INT16) {
      uint16_t u = (uint16_t)(int16_t)x;
      b[0] = (unsigned char)(u & 0xff), b[1] = (unsigned char)(u >> 8);
    }
    if (t == RF_DTYPE_FLOAT32) {
      float f = (float)x;
      uint32_t u;
      memcpy(&u, &f, 4);
      for (int k = 0; k < 4; k++) b[k] = (unsigned char)(u >> (8 * k));
    }
    for (size_t k = 0; k < w; k++) out[n * w + k] = big ? b[w - 1 - k] : b[k];
    expect[n] = x;
  }
  return 12 * w;
}

static void check_voxels(const rf_volume *v, rf_dtype t, const double *expect) {
  const rf_volume_info *in = rf_volume_get_info(v);
  assert_int_equal(in->dtype, t);
  assert_true(in->dims[0] == 3 && in->dims[1] == 2 && in->dims[2] == 2);
  for (int n = 0; n < 12; n++)
    assert_true(rf_volume_value(v, n % 3, (n / 3) % 2, n / 6) == expect[n]);
}

static void nrrd_file(const char *name, const char *type, const char *extra, const char *encoding,
                      const void *data, size_t n) {
  char hdr[1024];
  snprintf(hdr, sizeof hdr, "NRRD0004\ntype: %s\ndimension: 3\nsizes: 3 2 2\n%sencoding: %s\n\n",
           type, extra, encoding);
  rft_write(rft_path(name), hdr, strlen(hdr), data, n);
}

static void test_nrrd_types_and_endian(void **state) {
  (void)state;
  static const struct {
    const char *spelling;
    rf_dtype t;
  } types[] = {
      {"uchar", RF_DTYPE_UINT8},
      {"unsigned char", RF_DTYPE_UINT8},
      {"uint8", RF_DTYPE_UINT8},
      {"uint8_t", RF_DTYPE_UINT8},
      {"ushort", RF_DTYPE_UINT16},
      {"unsigned short", RF_DTYPE_UINT16},
      {"unsigned short int", RF_DTYPE_UINT16},
      {"uint16", RF_DTYPE_UINT16},
      {"uint16_t", RF_DTYPE_UINT16},
      {"short", RF_DTYPE_INT16},
      {"short int", RF_DTYPE_INT16},
      {"signed short", RF_DTYPE_INT16},
      {"signed short int", RF_DTYPE_INT16},
      {"int16", RF_DTYPE_INT16},
      {"int16_t", RF_DTYPE_INT16},
      {"float", RF_DTYPE_FLOAT32},
  };
  for (size_t i = 0; i < sizeof types / sizeof types[0]; i++) {
    for (int big = 0; big < 2; big++) {
      unsigned char data[48];
      double expect[12];
      size_t n = make_voxels(types[i].t, big, data, expect);
      nrrd_file("t.nrrd", types[i].spelling, big ? "endian: big\n" : "endian: little\n", "raw",
                data, n);
      rf_volume *v = rft_read_ok(rft_path("t.nrrd"), NULL);
      check_voxels(v, types[i].t, expect);
      rf_volume_close(&v);
    }
  }
}

static void test_nrrd_gzip_attached(void **state) {
  (void)state;
  unsigned char data[48], *gz;
  double expect[12];
  size_t n = make_voxels(RF_DTYPE_FLOAT32, 1, data, expect), gn;
  gz = gzip_bytes(data, n, &gn);
  nrrd_file("g.nrrd", "float", "endian: big\n", "gzip", gz, gn);
  rf_volume *v = rft_read_ok(rft_path("g.nrrd"), NULL);
  check_voxels(v, RF_DTYPE_FLOAT32, expect);
  rf_volume_close(&v);
  nrrd_file("g2.nrrd", "float", "endian: big\n", "gz", gz, gn);
  v = rft_read_ok(rft_path("g2.nrrd"), NULL);
  check_voxels(v, RF_DTYPE_FLOAT32, expect);
  rf_volume_close(&v);
  free(gz);

  /* byte skip with gzip drops decompressed bytes */
  unsigned char skipped[5 + 48];
  memset(skipped, 0xAB, 5);
  memcpy(skipped + 5, data, n);
  gz = gzip_bytes(skipped, 5 + n, &gn);
  nrrd_file("g3.nrrd", "float", "endian: big\nbyte skip: 5\n", "gzip", gz, gn);
  v = rft_read_ok(rft_path("g3.nrrd"), NULL);
  check_voxels(v, RF_DTYPE_FLOAT32, expect);
  rf_volume_close(&v);
  free(gz);
}

/* Two concatenated gzip members are one gzip stream. */
static void test_nrrd_gzip_members(void **state) {
  (void)state;
  unsigned char data[12], *a, *b, both[512];
  double expect[12];
  size_t n = make_voxels(RF_DTYPE_UINT8, 0, data, expect), na, nb;
  a = gzip_bytes(data, 5, &na);
  b = gzip_bytes(data + 5, n - 5, &nb);
  memcpy(both, a, na);
  memcpy(both + na, b, nb);
  nrrd_file("m.nrrd", "uchar", "", "gzip", both, na + nb);
  rf_volume *v = rft_read_ok(rft_path("m.nrrd"), NULL);
  check_voxels(v, RF_DTYPE_UINT8, expect);
  rf_volume_close(&v);
  free(a), free(b);
}

/* The header hdr written as name reads as the int16 voxels expect. */
static void header_reads(const char *name, const char *hdr, const double *expect) {
  rft_write(rft_path(name), hdr, strlen(hdr), NULL, 0);
  rf_volume *v = rft_read_ok(rft_path(name), NULL);
  check_voxels(v, RF_DTYPE_INT16, expect);
  rf_volume_close(&v);
}

static void test_nrrd_detached(void **state) {
  (void)state;
  unsigned char data[24], padded[64], *gz;
  double expect[12];
  size_t n = make_voxels(RF_DTYPE_INT16, 1, data, expect), gn;
  assert_int_equal(mkdir(rft_path("sub"), 0700), 0);
  rft_write(rft_path("sub/d.raw"), data, n, NULL, 0);
  const char *hdr =
      "NRRD0005\n# a comment\ncontent: test\ntype: short\ndimension: 3\n"
      "sizes: 3 2 2\nspacings: 0.5 1.25 2\nendian: big\nencoding: raw\n"
      "data file: d.raw\nmy key:=my value\n";
  rft_write(rft_path("sub/d.nhdr"), hdr, strlen(hdr), NULL, 0);
  rf_volume *v = rft_read_ok(rft_path("sub/d.nhdr"), NULL);
  check_voxels(v, RF_DTYPE_INT16, expect);
  const double *sp = rf_volume_get_info(v)->spacing;
  assert_true(sp[0] == 0.5 && sp[1] == 1.25 && sp[2] == 2);
  rf_volume_close(&v);

  /* line skip and byte skip in the data file */
  memcpy(padded, "two\nlines\nXYZ", 13);
  memcpy(padded + 13, data, n);
  rft_write(rft_path("sub/p.raw"), padded, 13 + n, NULL, 0);
  hdr =
      "NRRD0004\ntype: int16\ndimension: 3\nsizes: 3 2 2\nendian: big\nencoding: raw\n"
      "datafile: p.raw\nline skip: 2\nbyte skip: 3\n";
  header_reads("sub/p.nhdr", hdr, expect);

  /* gzip detached, with byte skip -1 being invalid there but fine for raw */
  gz = gzip_bytes(data, n, &gn);
  rft_write(rft_path("sub/g.raw.gz"), gz, gn, NULL, 0);
  free(gz);
  hdr =
      "NRRD0004\ntype: int16\ndimension: 3\nsizes: 3 2 2\nendian: big\nencoding: gzip\n"
      "data file: g.raw.gz\n";
  header_reads("sub/g.nhdr", hdr, expect);
  hdr =
      "NRRD0004\ntype: int16\ndimension: 3\nsizes: 3 2 2\nendian: big\nencoding: raw\n"
      "data file: p.raw\nbyte skip: -1\n";
  header_reads("sub/e.nhdr", hdr, expect);

  /* the data file's name is relative to the header, not to the cwd */
  hdr =
      "NRRD0004\ntype: int16\ndimension: 3\nsizes: 3 2 2\nendian: big\nencoding: raw\n"
      "data file: sub/d.raw\n";
  rft_write(rft_path("sub/wrong.nhdr"), hdr, strlen(hdr), NULL, 0);
  rft_read_fails(rft_path("sub/wrong.nhdr"), NULL, RF_ENOENT, "data file");
}

static void test_nrrd_space_directions(void **state) {
  (void)state;
  unsigned char data[12];
  double expect[12];
  size_t n = make_voxels(RF_DTYPE_UINT8, 0, data, expect);
  nrrd_file("s.nrrd", "uint8",
            "space: right-anterior-superior\nspace directions: (0,-1.5,0) (2, 0, 0) (0,0,0.25)\n"
            "space origin: (1,2,3)\nkinds: domain domain domain\ncenters: cell cell cell\n",
            "raw", data, n);
  rf_volume *v = rft_read_ok(rft_path("s.nrrd"), NULL);
  const double *sp = rf_volume_get_info(v)->spacing;
  assert_true(sp[0] == 1.5 && sp[1] == 2 && sp[2] == 0.25);
  check_voxels(v, RF_DTYPE_UINT8, expect);
  rf_volume_close(&v);
  /* no spacing at all: 1 */
  nrrd_file("s1.nrrd", "uint8", "", "raw", data, n);
  v = rft_read_ok(rft_path("s1.nrrd"), NULL);
  sp = rf_volume_get_info(v)->spacing;
  assert_true(sp[0] == 1 && sp[1] == 1 && sp[2] == 1);
  rf_volume_close(&v);
}

/* CRLF line ends, content sniffing under an unrelated extension, trailing
 * data ignored. */
static void test_nrrd_tolerated(void **state) {
  (void)state;
  unsigned char data[13];
  double expect[12];
  size_t n = make_voxels(RF_DTYPE_UINT8, 0, data, expect);
  data[12] = 99;
  const char *hdr =
      "NRRD0001\r\ntype: uchar\r\ndimension: 3\r\nsizes: 3 2 2\r\nencoding: raw\r\n\r\n";
  rft_write(rft_path("crlf.dat"), hdr, strlen(hdr), data, n + 1);
  rf_volume *v = rft_read_ok(rft_path("crlf.dat"), NULL);
  check_voxels(v, RF_DTYPE_UINT8, expect);
  rf_volume_close(&v);
}

typedef struct bad_case {
  const char *name;
  const char *fields; /* after the magic line; NULL data means none */
  rf_status want;
  const char *word;
} bad_case;

static void test_nrrd_errors(void **state) {
  (void)state;
  static const bad_case cases[] = {
      {"trunc.nrrd", "type: uint8\ndimension: 3\nsizes: 4 4 4\nencoding: raw\n", RF_ETRUNC,
       "expected 64"},
      {"dim2.nrrd", "type: uint8\ndimension: 2\nsizes: 3 4\nencoding: raw\n", RF_EFORMAT,
       "dimension is 2"},
      {"dim4.nrrd", "type: uint8\ndimension: 4\nsizes: 3 2 2 1\nencoding: raw\n", RF_EFORMAT,
       "dimension is 4"},
      {"type.nrrd", "type: complex\ndimension: 3\nsizes: 3 2 2\nencoding: raw\n", RF_EDTYPE,
       "unknown type 'complex'"},
      {"int64.nrrd", "type: int64\ndimension: 3\nsizes: 3 2 2\nencoding: raw\n", RF_EDTYPE,
       "unsupported type 'int64'"},
      {"block.nrrd", "type: block\ndimension: 3\nsizes: 3 2 2\nencoding: raw\n", RF_EDTYPE,
       "unsupported type 'block'"},
      {"double.nrrd", "type: double\ndimension: 3\nsizes: 3 2 2\nencoding: raw\n", RF_EFORMAT,
       "missing endian field (needed for type float64)"},
      {"bz.nrrd", "type: uint8\ndimension: 3\nsizes: 3 2 2\nencoding: bzip2\n", RF_EFORMAT,
       "unsupported encoding 'bzip2'"},
      {"hex.nrrd", "type: uint8\ndimension: 3\nsizes: 3 2 2\nencoding: hex\n", RF_EFORMAT,
       "unsupported encoding 'hex'"},
      {"enc.nrrd", "type: uint8\ndimension: 3\nsizes: 3 2 2\nencoding: zip\n", RF_EFORMAT,
       "unknown encoding 'zip'"},
      {"ovf.nrrd",
       "type: uint8\ndimension: 3\nsizes: 4294967296 4294967296 4294967296\nencoding: raw\n",
       RF_EOVERFLOW, "overflow"},
      {"ovf2.nrrd",
       "type: float\ndimension: 3\nsizes: 2147483648 2147483648 2\nendian: little\nencoding: raw\n",
       RF_EOVERFLOW, "overflow"},
      {"ovf3.nrrd", "type: uint8\ndimension: 3\nsizes: 99999999999999999999 1 1\nencoding: raw\n",
       RF_EOVERFLOW, "overflows"},
      {"nan.nrrd", "type: uint8\ndimension: 3\nsizes: 3 2 2\nspacings: 1 nan 1\nencoding: raw\n",
       RF_ERANGE, "spacing nan (spacings) is not a number in [1e-06, 1000000]"},
      {"neg.nrrd", "type: uint8\ndimension: 3\nsizes: 3 2 2\nspacings: 1 1 -2\nencoding: raw\n",
       RF_ERANGE, "spacing -2 (spacings) is not a number in [1e-06, 1000000]"},
      {"zero.nrrd", "type: uint8\ndimension: 3\nsizes: 3 2 2\nspacings: 0 1 1\nencoding: raw\n",
       RF_ERANGE, "spacing 0 (spacings) is not a number in [1e-06, 1000000]"},
      {"tiny.nrrd", "type: uint8\ndimension: 3\nsizes: 3 2 2\nspacings: 1e-300 1 1\nencoding: raw\n",
       RF_ERANGE, "spacing 1e-300 (spacings) is not a number in [1e-06, 1000000]"},
      {"tinydir.nrrd",
       "type: uint8\ndimension: 3\nsizes: 3 2 2\nspace: right-anterior-superior\n"
       "space directions: (1e-200,0,0) (0,1,0) (0,0,1)\nencoding: raw\n",
       RF_ERANGE, "spacing 1e-200 (space directions) is not a number in [1e-06, 1000000]"},
      {"hugedir.nrrd",
       "type: uint8\ndimension: 3\nsizes: 3 2 2\nspace: right-anterior-superior\n"
       "space directions: (0,0,3e6) (0,1,0) (1,0,0)\nencoding: raw\n",
       RF_ERANGE, "spacing 3000000 (space directions) is not a number in [1e-06, 1000000]"},
      {"inf.nrrd", "type: uint8\ndimension: 3\nsizes: 3 2 2\nspacings: 1 1 inf\nencoding: raw\n",
       RF_ERANGE, "spacing inf (spacings) is not a number in [1e-06, 1000000]"},
      {"size0.nrrd", "type: uint8\ndimension: 3\nsizes: 3 0 2\nencoding: raw\n", RF_ERANGE,
       "size 0"},
      {"sizes2.nrrd", "type: uint8\ndimension: 3\nsizes: 3 2\nencoding: raw\n", RF_EFORMAT,
       "sizes field has 2 values, want 3"},
      {"sizesx.nrrd", "type: uint8\ndimension: 3\nsizes: 3 two 2\nencoding: raw\n", RF_EFORMAT,
       "'two' is not an integer"},
      {"sp2.nrrd", "type: uint8\ndimension: 3\nsizes: 3 2 2\nspacings: 1 1\nencoding: raw\n",
       RF_EFORMAT, "spacings field has 2 values"},
      {"notype.nrrd", "dimension: 3\nsizes: 3 2 2\nencoding: raw\n", RF_EFORMAT, "missing type"},
      {"nodim.nrrd", "type: uint8\nsizes: 3 2 2\nencoding: raw\n", RF_EFORMAT, "missing dimension"},
      {"noenc.nrrd", "type: uint8\ndimension: 3\nsizes: 3 2 2\n", RF_EFORMAT, "missing encoding"},
      {"noend.nrrd", "type: uint16\ndimension: 3\nsizes: 3 2 2\nencoding: raw\n", RF_EFORMAT,
       "missing endian"},
      {"badend.nrrd", "type: uint16\ndimension: 3\nsizes: 3 2 2\nendian: middle\nencoding: raw\n",
       RF_EFORMAT, "unknown endian 'middle'"},
      {"field.nrrd", "type: uint8\ndimension: 3\nsizes: 3 2 2\ncolour: red\nencoding: raw\n",
       RF_EFORMAT, "unknown field 'colour'"},
      {"twice.nrrd", "type: uint8\ndimension: 3\nsizes: 3 2 2\nsizes: 3 2 2\nencoding: raw\n",
       RF_EFORMAT, "'sizes' appears twice"},
      {"nofield.nrrd", "type: uint8\nthis is not a field\n", RF_EFORMAT, "line 3 is not a field"},
      {"oblique.nrrd",
       "type: uint8\ndimension: 3\nsizes: 3 2 2\nspace directions: (1,1,0) (0,1,0) "
       "(0,0,1)\nencoding: raw\n",
       RF_EFORMAT, "not axis-aligned"},
      {"parallel.nrrd",
       "type: uint8\ndimension: 3\nsizes: 3 2 2\nspace directions: (1,0,0) (2,0,0) "
       "(0,0,1)\nencoding: raw\n",
       RF_EFORMAT, "not axis-aligned"},
      {"dirnone.nrrd",
       "type: uint8\ndimension: 3\nsizes: 3 2 2\nspace directions: none (0,1,0) (0,0,1)\nencoding: "
       "raw\n",
       RF_EFORMAT, "'none'"},
      {"dir2.nrrd",
       "type: uint8\ndimension: 3\nsizes: 3 2 2\nspace directions: (1,0) (0,1) (0,0)\nencoding: "
       "raw\n",
       RF_EFORMAT, "not a 3-vector"},
      {"dirnan.nrrd",
       "type: uint8\ndimension: 3\nsizes: 3 2 2\nspace directions: (nan,0,0) (0,1,0) "
       "(0,0,1)\nencoding: raw\n",
       RF_ERANGE, "not finite"},
      {"dirzero.nrrd",
       "type: uint8\ndimension: 3\nsizes: 3 2 2\nspace directions: (0,0,0) (0,1,0) "
       "(0,0,1)\nencoding: raw\n",
       RF_ERANGE, "zero length"},
      {"both.nrrd",
       "type: uint8\ndimension: 3\nsizes: 3 2 2\nspacings: 1 1 1\nspace directions: (1,0,0) "
       "(0,1,0) (0,0,1)\nencoding: raw\n",
       RF_EFORMAT, "both spacings and space directions"},
      {"kinds.nrrd",
       "type: uint8\ndimension: 3\nsizes: 3 2 2\nkinds: RGB-color domain domain\nencoding: raw\n",
       RF_EFORMAT, "kind 'RGB-color'"},
      {"list.nhdr", "type: uint8\ndimension: 3\nsizes: 3 2 2\nencoding: raw\ndata file: LIST\n",
       RF_EFORMAT, "LIST"},
      {"pattern.nhdr",
       "type: uint8\ndimension: 3\nsizes: 3 2 2\nencoding: raw\ndata file: s%03d.raw 1 2 1\n",
       RF_EFORMAT, "pattern"},
      {"nodata.nhdr",
       "type: uint8\ndimension: 3\nsizes: 3 2 2\nencoding: raw\ndata file: absent.raw\n", RF_ENOENT,
       "data file 'absent.raw'"},
      {"skip.nrrd", "type: uint8\ndimension: 3\nsizes: 3 2 2\nbyte skip: -2\nencoding: raw\n",
       RF_EFORMAT, "byte skip -2"},
      {"gzskip.nrrd", "type: uint8\ndimension: 3\nsizes: 3 2 2\nbyte skip: -1\nencoding: gzip\n",
       RF_EFORMAT, "byte skip -1 needs raw"},
      {"lskip.nrrd", "type: uint8\ndimension: 3\nsizes: 3 2 2\nline skip: 5\nencoding: raw\n",
       RF_ETRUNC, "skipped lines"},
  };
  for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
    char text[1024];
    snprintf(text, sizeof text, "NRRD0004\n%s\n", cases[i].fields);
    rft_write(rft_path(cases[i].name), text, strlen(text), "abc", 3);
    rft_read_fails(rft_path(cases[i].name), NULL, cases[i].want, cases[i].word);
  }
}

static void test_nrrd_bad_bytes(void **state) {
  (void)state;
  char text[6000];
  /* not NRRD at all, under an NRRD name */
  rft_write(rft_path("junk.nrrd"), "hello\n", 6, NULL, 0);
  rft_read_fails(rft_path("junk.nrrd"), NULL, RF_EFORMAT, "not an NRRD file");
  rft_write(rft_path("v9.nrrd"), "NRRD0009\n", 9, NULL, 0);
  rft_read_fails(rft_path("v9.nrrd"), NULL, RF_EFORMAT, "not an NRRD file");
  rft_write(rft_path("empty.nrrd"), "", 0, NULL, 0);
  rft_read_fails(rft_path("empty.nrrd"), NULL, RF_EFORMAT, "not an NRRD file");
  /* a line longer than the bound */
  memset(text, 'x', sizeof text);
  memcpy(text, "NRRD0004\ncontent: ", 18);
  text[sizeof text - 1] = '\n';
  rft_write(rft_path("long.nrrd"), text, sizeof text, NULL, 0);
  rft_read_fails(rft_path("long.nrrd"), NULL, RF_EFORMAT, "longer than");
  rft_write(rft_path("nul.nrrd"), "NRRD0004\ntype: uc\0har\n", 22, NULL, 0);
  rft_read_fails(rft_path("nul.nrrd"), NULL, RF_EFORMAT, "NUL byte");
}

static void test_nrrd_bad_gzip(void **state) {
  (void)state;
  unsigned char data[4096], *gz;
  size_t gn;
  for (size_t i = 0; i < sizeof data; i++) data[i] = (unsigned char)(i * 7 % 251);
  gz = gzip_bytes(data, sizeof data, &gn);
  const char *hdr = "NRRD0004\ntype: uint8\ndimension: 3\nsizes: 16 16 16\nencoding: gzip\n\n";
  rft_write(rft_path("gzcut.nrrd"), hdr, strlen(hdr), gz, gn / 2);
  rft_read_fails(rft_path("gzcut.nrrd"), NULL, RF_ETRUNC, "gzip data ends");
  rft_write(rft_path("gztrailer.nrrd"), hdr, strlen(hdr), gz, gn - 4);
  rft_read_fails(rft_path("gztrailer.nrrd"), NULL, RF_ETRUNC, "gzip");
  gz[gn - 6] ^= 0x55; /* the CRC */
  rft_write(rft_path("gzcrc.nrrd"), hdr, strlen(hdr), gz, gn);
  rft_read_fails(rft_path("gzcrc.nrrd"), NULL, RF_ECORRUPT, "corrupt gzip");
  rft_write(rft_path("gzjunk.nrrd"), hdr, strlen(hdr), "this is not gzip at all", 23);
  rft_read_fails(rft_path("gzjunk.nrrd"), NULL, RF_ECORRUPT, "corrupt gzip");
  free(gz);
  /* a tiny file claiming a huge volume is refused before allocating it */
  hdr = "NRRD0004\ntype: uint8\ndimension: 3\nsizes: 100000 100000 10000\nencoding: gzip\n\n";
  rft_write(rft_path("gzbig.nrrd"), hdr, strlen(hdr), "xx", 2);
  rft_read_fails(rft_path("gzbig.nrrd"), NULL, RF_ETRUNC, "cannot hold");
  hdr = "NRRD0004\ntype: uint8\ndimension: 3\nsizes: 100000 100000 10000\nencoding: raw\n\n";
  rft_write(rft_path("rawbig.nrrd"), hdr, strlen(hdr), "xx", 2);
  rft_read_fails(rft_path("rawbig.nrrd"), NULL, RF_ETRUNC, "data is 2 bytes");
}

/* Error lines are bounded by errlen and errbuf may be NULL. */
static void test_errbuf_bounds(void **state) {
  (void)state;
  char small[12];
  rf_volume *v = NULL;
  memset(small, 'Z', sizeof small);
  assert_int_equal(rf_volume_read(rft_path("nope.nrrd"), NULL, &v, small, 8), RF_ENOENT);
  assert_int_equal(strlen(small), 7);
  assert_int_equal(small[8], 'Z');
  assert_int_equal(rf_volume_read(rft_path("nope.nrrd"), NULL, &v, NULL, 0), RF_ENOENT);
}

/* Every prefix and many random mutations of a valid file are read or
 * rejected, never crash (the build's ASan/UBSan runs make this sharper). */
static void test_nrrd_mutations(void **state) {
  (void)state;
  unsigned char data[48], file[512], mut[512];
  double expect[12];
  const char *hdr =
      "NRRD0004\ntype: float\ndimension: 3\nsizes: 3 2 2\nspacings: 1 2 3\n"
      "endian: big\nencoding: gzip\n\n";
  size_t n = make_voxels(RF_DTYPE_FLOAT32, 1, data, expect), gn, hn = strlen(hdr);
  unsigned char *gz = gzip_bytes(data, n, &gn);
  memcpy(file, hdr, hn);
  memcpy(file + hn, gz, gn);
  free(gz);
  size_t total = hn + gn;
  for (size_t len = 0; len <= total; len++) {
    rft_write(rft_path("cut.nrrd"), file, len, NULL, 0);
    rf_status s = rft_read_any(rft_path("cut.nrrd"), 0);
    assert_true(len == total ? s == RF_OK : s != RF_OK);
  }
  uint64_t seed = 12345;
  for (int round = 0; round < 2000; round++) {
    memcpy(mut, file, total);
    for (int k = 0; k < 1 + round % 4; k++) {
      seed = seed * 6364136223846793005ull + 1442695040888963407ull;
      mut[(seed >> 33) % total] = (unsigned char)(seed >> 20);
    }
    rft_write(rft_path("mut.nrrd"), mut, total, NULL, 0);
    rft_read_any(rft_path("mut.nrrd"), 0);
  }
}

/* The helpers big-endian hosts (and big-endian files) rely on. */
static void test_helpers(void **state) {
  (void)state;
  unsigned char b[8] = {1, 2, 3, 4, 5, 6, 7, 8};
  rf__swap_bytes(b, 4, 2);
  assert_memory_equal(b, "\2\1\4\3\6\5\10\7", 8);
  rf__swap_bytes(b, 2, 4);
  assert_memory_equal(b, "\3\4\1\2\7\10\5\6", 8);
  const uint16_t one = 1;
  assert_int_equal(rf__host_little(), *(const unsigned char *)&one == 1);
  assert_true(rf__has_ext("a/b.NRRD", ".nrrd"));
  assert_true(rf__has_ext(".nhdr", ".nhdr"));
  assert_false(rf__has_ext("nhdr", ".nhdr"));
  assert_false(rf__has_ext("x.nrrd.gz", ".nrrd"));
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_helpers),
      cmocka_unit_test(test_missing_and_not_regular),
      cmocka_unit_test(test_raw_with_hints),
      cmocka_unit_test(test_raw_errors),
      cmocka_unit_test(test_nrrd_types_and_endian),
      cmocka_unit_test(test_nrrd_gzip_attached),
      cmocka_unit_test(test_nrrd_gzip_members),
      cmocka_unit_test(test_nrrd_detached),
      cmocka_unit_test(test_nrrd_space_directions),
      cmocka_unit_test(test_nrrd_tolerated),
      cmocka_unit_test(test_nrrd_errors),
      cmocka_unit_test(test_nrrd_bad_bytes),
      cmocka_unit_test(test_nrrd_bad_gzip),
      cmocka_unit_test(test_errbuf_bounds),
      cmocka_unit_test(test_nrrd_mutations),
  };
  return cmocka_run_group_tests(tests, rft_setup, rft_teardown);
}
