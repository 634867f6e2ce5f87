/* MetaImage reader: files written here the way ITK's MetaImageIO writes
 * them (.mha with LOCAL data, .mhd + .raw, .zraw / CompressedData), for every
 * MET type, both byte orders (each spelling of the byte-order key), with
 * ElementSpacing, HeaderSize, 2-D; each must read as exactly the same voxels
 * given raw. Then every bad field, truncation and random mutations. */
#include "formats_util.h"

static const struct {
  const char *name;
  rf__stype t;
} types[] = {{"MET_UCHAR", RF__ST_U8},  {"MET_CHAR", RF__ST_S8},  {"MET_USHORT", RF__ST_U16},
             {"MET_SHORT", RF__ST_S16}, {"MET_UINT", RF__ST_U32}, {"MET_INT", RF__ST_S32},
             {"MET_FLOAT", RF__ST_F32}, {"MET_DOUBLE", RF__ST_F64}};
#define NTYPES (sizeof types / sizeof types[0])

static const int64_t DIMS[3] = {5, 4, 3};
static const double SP[3] = {0.5, 0.75, 2.0};

/* An ITK-style header; data_file is LOCAL or a name; extra lines go before
 * ElementDataFile. */
static void header(char *h, size_t cap, const char *type, const char *order_key, int msb,
                   const char *extra, const char *data_file) {
  snprintf(h, cap,
           "ObjectType = Image\nNDims = 3\nBinaryData = True\n%s = %s\n"
           "CompressedData = False\nTransformMatrix = 1 0 0 0 1 0 0 0 1\n"
           "Offset = -10 20.5 3\nCenterOfRotation = 0 0 0\nAnatomicalOrientation = RAI\n"
           "ElementSpacing = 0.5 0.75 2\nDimSize = 5 4 3\n%sElementType = %s\n"
           "ElementDataFile = %s\n",
           order_key, msb ? "True" : "False", extra, type, data_file);
}

static void expected(rf__stype t, const double *v, size_t n, double *e) {
  for (size_t i = 0; i < n; i++)
    e[i] = fu_dtype(t) == RF_DTYPE_FLOAT32 ? (double)(float)v[i] : v[i];
}

static void check(const char *path, rf__stype t, const double *e) {
  rf_volume *v = rft_read_ok(path, NULL), *r = fu_raw_ref(DIMS, SP, fu_dtype(t), e);
  fu_same_volume(v, r);
  rf_volume_close(&v);
  rf_volume_close(&r);
}

/* Every type x both byte orders x .mha / .mhd+.raw, cycling the key names. */
static void test_types_orders_files(void **state) {
  (void)state;
  static const char *const keys[] = {"BinaryDataByteOrderMSB", "ByteOrderMSB",
                                     "ElementByteOrderMSB"};
  char h[2048];
  double v[60], e[60];
  int k = 0;
  for (size_t i = 0; i < NTYPES; i++)
    for (int msb = 0; msb < 2; msb++) {
      size_t w = rf__stype_size(types[i].t);
      fu_values(types[i].t, 60, v);
      expected(types[i].t, v, 60, e);
      unsigned char *b = fu_encode(types[i].t, v, 60, msb);
      header(h, sizeof h, types[i].name, keys[k++ % 3], msb, "", "LOCAL");
      rft_write(rft_path("t.mha"), h, strlen(h), b, 60 * w);
      check(rft_path("t.mha"), types[i].t, e);
      header(h, sizeof h, types[i].name, keys[k++ % 3], msb, "", "t data.raw");
      rft_write(rft_path("t.mhd"), h, strlen(h), NULL, 0);
      rft_write(rft_path("t data.raw"), b, 60 * w, NULL, 0);
      check(rft_path("t.mhd"), types[i].t, e);
      free(b);
    }
}

/* CompressedData (zlib) attached and detached; HeaderSize n and -1; CRLF
 * lines; 2-D; missing spacing gives 1. */
static void test_variants(void **state) {
  (void)state;
  char h[2048];
  double v[60], e[60];
  size_t zn;
  fu_values(RF__ST_S16, 60, v);
  expected(RF__ST_S16, v, 60, e);
  unsigned char *b = fu_encode(RF__ST_S16, v, 60, 1), *z = fu_zlib(b, 120, &zn), junk[100];
  char extra[128];
  snprintf(extra, sizeof extra, "CompressedData = True\nCompressedDataSize = %zu\n", zn);
  header(h, sizeof h, "MET_SHORT", "BinaryDataByteOrderMSB", 1, "", "LOCAL");
  char *cd = strstr(h, "CompressedData = False\n");
  memmove(cd, cd + 23, strlen(cd + 23) + 1); /* the header names it once, below */
  char h2[2048];
  snprintf(h2, sizeof h2, "%.*s%s%s", (int)(strstr(h, "ElementDataFile") - h), h, extra,
           "ElementDataFile = LOCAL\n");
  rft_write(rft_path("z.mha"), h2, strlen(h2), z, zn);
  check(rft_path("z.mha"), RF__ST_S16, e);
  snprintf(h2, sizeof h2, "%.*s%s%s", (int)(strstr(h, "ElementDataFile") - h), h, extra,
           "ElementDataFile = z.zraw\n");
  rft_write(rft_path("z.mhd"), h2, strlen(h2), NULL, 0);
  rft_write(rft_path("z.zraw"), z, zn, NULL, 0);
  check(rft_path("z.mhd"), RF__ST_S16, e);
  memset(junk, 0x5a, sizeof junk);
  header(h, sizeof h, "MET_SHORT", "ByteOrderMSB", 1, "HeaderSize = 100\n", "hs.raw");
  rft_write(rft_path("hs.mhd"), h, strlen(h), NULL, 0);
  rft_write(rft_path("hs.raw"), junk, 100, b, 120);
  check(rft_path("hs.mhd"), RF__ST_S16, e);
  header(h, sizeof h, "MET_SHORT", "ByteOrderMSB", 1, "HeaderSize = -1\n", "hs.raw");
  rft_write(rft_path("hs1.mhd"), h, strlen(h), NULL, 0);
  check(rft_path("hs1.mhd"), RF__ST_S16, e);
  const char *crlf = "ObjectType = Image\r\nNDims = 2\r\nDimSize = 6 10\r\nElementType = "
                     "MET_SHORT\r\nElementByteOrderMSB = True\r\nElementDataFile = LOCAL\r\n";
  rft_write(rft_path("2d.mha"), crlf, strlen(crlf), b, 120);
  rf_volume *r = rft_read_ok(rft_path("2d.mha"), NULL);
  const rf_volume_info *in = rf_volume_get_info(r);
  assert_true(in->dims[0] == 6 && in->dims[1] == 10 && in->dims[2] == 1);
  assert_true(in->spacing[0] == 1 && in->spacing[1] == 1 && in->spacing[2] == 1);
  for (int i = 0; i < 60; i++) assert_true(rf_volume_value(r, i % 6, i / 6, 0) == e[i]);
  rf_volume_close(&r);
  free(b);
  free(z);
}

static void test_bad_fields(void **state) {
  (void)state;
  static const struct {
    const char *name, *text;
    rf_status want;
    const char *word;
  } cases[] = {
      {"nondims.mha", "DimSize = 5 4 3\nElementType = MET_UCHAR\nElementDataFile = LOCAL\n", RF_EFORMAT, "missing NDims"},
      {"nosize.mha", "NDims = 3\nElementType = MET_UCHAR\nElementDataFile = LOCAL\n", RF_EFORMAT, "missing DimSize"},
      {"notype.mha", "NDims = 3\nDimSize = 5 4 3\nElementDataFile = LOCAL\n", RF_EFORMAT, "missing ElementType"},
      {"nofile.mha", "NDims = 3\nDimSize = 5 4 3\nElementType = MET_UCHAR\n", RF_EFORMAT, "missing ElementDataFile"},
      {"ndims4.mha", "NDims = 4\n", RF_EFORMAT, "NDims is 4"},
      {"ndims0.mha", "NDims = 0\n", RF_ERANGE, "NDims is 0"},
      {"ndimsx.mha", "NDims = three\n", RF_EFORMAT, "NDims 'three' is not an integer"},
      {"count.mha", "NDims = 3\nDimSize = 5 4\nElementType = MET_UCHAR\nElementDataFile = LOCAL\n", RF_EFORMAT, "DimSize has 2 values, NDims is 3"},
      {"size0.mha", "NDims = 3\nDimSize = 5 0 3\n", RF_ERANGE, "DimSize value 0"},
      {"sizefr.mha", "NDims = 3\nDimSize = 5 2.5 3\n", RF_ERANGE, "DimSize value 2.5"},
      {"sizex.mha", "NDims = 3\nDimSize = 5 x 3\n", RF_EFORMAT, "DimSize has a value"},
      {"size4.mha", "NDims = 3\nDimSize = 5 4 3 2\n", RF_EFORMAT, "DimSize has more than 3"},
      {"long.mha", "ElementType = MET_LONG\n", RF_EDTYPE, "MET_LONG is not supported"},
      {"arr.mha", "ElementType = MET_FLOAT_ARRAY\n", RF_EDTYPE, "MET_FLOAT_ARRAY"},
      {"foo.mha", "ElementType = float\n", RF_EDTYPE, "'float' is not a MetaImage type"},
      {"sp0.mha", "ElementSpacing = 1 0 1\n", RF_ERANGE, "spacing 0 (ElementSpacing) is not a number in [1e-06, 1000000]"},
      {"spnan.mha", "ElementSpacing = 1 nan 1\n", RF_ERANGE, "spacing nan (ElementSpacing) is not a number in [1e-06, 1000000]"},
      {"spn.mha", "NDims = 3\nDimSize = 5 4 3\nElementSpacing = 1 1\nElementType = MET_UCHAR\nElementDataFile = LOCAL\n", RF_EFORMAT, "ElementSpacing has 2 values"},
      {"twice.mha", "NDims = 3\nNDims = 3\n", RF_EFORMAT, "NDims appears twice"},
      {"order2.mha", "ByteOrderMSB = True\nBinaryDataByteOrderMSB = True\n", RF_EFORMAT, "appears twice"},
      {"bool.mha", "ByteOrderMSB = maybe\n", RF_EFORMAT, "ByteOrderMSB is 'maybe'"},
      {"ascii.mha", "BinaryData = False\n", RF_EFORMAT, "BinaryData False"},
      {"chan.mha", "ElementNumberOfChannels = 3\n", RF_EFORMAT, "ElementNumberOfChannels is 3"},
      {"obj.mha", "ObjectType = Mesh\n", RF_EFORMAT, "ObjectType is 'Mesh'"},
      {"oblique.mha", "TransformMatrix = 0.7 0.7 0 -0.7 0.7 0 0 0 1\n", RF_EFORMAT, "not axis-aligned"},
      {"mat8.mha", "TransformMatrix = 1 0 0 0 1 0 0 0\n", RF_EFORMAT, "has 8 values"},
      {"list.mha", "ElementDataFile = LIST\n", RF_EFORMAT, "LIST"},
      {"pat.mha", "ElementDataFile = slice%03d.raw 1 3 1\n", RF_EFORMAT, "pattern"},
      {"empty.mha", "ElementDataFile =\n", RF_EFORMAT, "ElementDataFile is empty"},
      {"noeq.mha", "NDims 3\n", RF_EFORMAT, "line 1 is not 'Key = Value'"},
      {"hs.mha", "HeaderSize = -2\n", RF_ERANGE, "HeaderSize is -2"},
      {"csize.mha", "CompressedDataSize = -5\n", RF_ERANGE, "CompressedDataSize is -5"},
      {"nul.mha", "NDims = 3\nDim\0Size = 1\n", RF_EFORMAT, "NUL byte"},
      {"absent.mhd", "NDims = 3\nDimSize = 5 4 3\nElementType = MET_UCHAR\nElementDataFile = absent.raw\n", RF_ENOENT, "absent.raw"},
      {"trunc.mha", "NDims = 3\nDimSize = 5 4 3\nElementType = MET_SHORT\nElementDataFile = LOCAL\n", RF_ETRUNC, "expected 120"},
      {"huge.mha", "NDims = 3\nDimSize = 100000 100000 1000\nElementType = MET_UCHAR\nElementDataFile = LOCAL\n", RF_ETRUNC, "expected"},
      {"hugez.mha", "NDims = 3\nDimSize = 100000 100000 1000\nElementType = MET_UCHAR\nCompressedData = True\nElementDataFile = LOCAL\n", RF_ETRUNC, "cannot hold"},
      {"ovf.mha", "NDims = 3\nDimSize = 4294967296 4294967296 4294967296\nElementType = MET_UCHAR\nElementDataFile = LOCAL\n", RF_EOVERFLOW, "too large"},
      {"badz.mha", "NDims = 3\nDimSize = 5 4 3\nElementType = MET_UCHAR\nCompressedData = True\nElementDataFile = LOCAL\n", RF_ECORRUPT, "corrupt zlib"},
  };
  char junk[100];
  memset(junk, 'x', sizeof junk);
  for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
    size_t n = strlen(cases[i].text);
    if (strcmp(cases[i].name, "nul.mha") == 0) n = 22;
    size_t nj = strcmp(cases[i].name, "nofile.mha") == 0 ? 0 : 100;
    rft_write(rft_path(cases[i].name), cases[i].text, n, junk, nj);
    rft_read_fails(rft_path(cases[i].name), NULL, cases[i].want, cases[i].word);
  }
  char h[5000];
  memset(h, 'a', sizeof h);
  memcpy(h, "Comment = ", 10);
  rft_write(rft_path("line.mha"), h, sizeof h, NULL, 0);
  rft_read_fails(rft_path("line.mha"), NULL, RF_EFORMAT, "longer than");
}

static void test_bad_data(void **state) {
  (void)state;
  char h[2048];
  double v[60];
  size_t zn;
  fu_values(RF__ST_F64, 60, v);
  v[33] = -1e200;
  unsigned char *b = fu_encode(RF__ST_F64, v, 60, 0), *z = fu_zlib(b, 480, &zn);
  header(h, sizeof h, "MET_DOUBLE", "ByteOrderMSB", 0, "", "LOCAL");
  rft_write(rft_path("f64.mha"), h, strlen(h), b, 480);
  rft_read_fails(rft_path("f64.mha"), NULL, RF_ERANGE, "voxel 33 value -1e+200");
  header(h, sizeof h, "MET_DOUBLE", "ByteOrderMSB", 0, "", "short.raw");
  rft_write(rft_path("short.mhd"), h, strlen(h), NULL, 0);
  rft_write(rft_path("short.raw"), b, 479, NULL, 0);
  rft_read_fails(rft_path("short.mhd"), NULL, RF_ETRUNC, "data is 479 bytes, expected 480");
  header(h, sizeof h, "MET_UCHAR", "ByteOrderMSB", 0, "HeaderSize = 500\n", "short.raw");
  rft_write(rft_path("hs.mhd"), h, strlen(h), NULL, 0);
  rft_read_fails(rft_path("hs.mhd"), NULL, RF_ETRUNC, "HeaderSize 500 is beyond");
  header(h, sizeof h, "MET_DOUBLE", "ByteOrderMSB", 0, "CompressedData = True\n", "LOCAL");
  char *cd = strstr(h, "CompressedData = False\n");
  memmove(cd, cd + 23, strlen(cd + 23) + 1);
  rft_write(rft_path("zcut.mha"), h, strlen(h), z, zn / 2);
  rft_read_fails(rft_path("zcut.mha"), NULL, RF_ETRUNC, "zlib data ends after");
  z[zn - 1] ^= 1; /* the Adler-32 */
  rft_write(rft_path("zsum.mha"), h, strlen(h), z, zn);
  rft_read_fails(rft_path("zsum.mha"), NULL, RF_ECORRUPT, "corrupt zlib");
  free(b);
  free(z);
}

static void test_mutations(void **state) {
  (void)state;
  char h[2048];
  unsigned char file[4096];
  double v[60];
  size_t zn;
  fu_values(RF__ST_U16, 60, v);
  unsigned char *b = fu_encode(RF__ST_U16, v, 60, 1), *z = fu_zlib(b, 120, &zn);
  header(h, sizeof h, "MET_USHORT", "ByteOrderMSB", 1, "", "LOCAL");
  size_t hn = strlen(h);
  memcpy(file, h, hn);
  memcpy(file + hn, b, 120);
  fu_mutations("m.mha", file, hn + 120, 3, 1500);
  header(h, sizeof h, "MET_USHORT", "ByteOrderMSB", 1, "", "LOCAL");
  char *cd = strstr(h, "= False\nTransform");
  memcpy(cd, "= True \n", 8);
  hn = strlen(h);
  memcpy(file, h, hn);
  memcpy(file + hn, z, zn);
  fu_mutations("mz.mha", file, hn + zn, 3, 1500);
  free(b);
  free(z);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_types_orders_files), cmocka_unit_test(test_variants),
      cmocka_unit_test(test_bad_fields),         cmocka_unit_test(test_bad_data),
      cmocka_unit_test(test_mutations),
  };
  return cmocka_run_group_tests(tests, rft_setup, rft_teardown);
}
