/* NRRD ascii encoding, written the way pynrrd writes it (one row of x
 * values per line) and in teem's looser forms (any blanks, commas), for
 * every type, attached and detached; each must read as exactly the same
 * voxels given raw. Then values that are not numbers, not of the type, too
 * few, too long, and random mutations. */
#include "formats_util.h"

static const struct {
  const char *name;
  rf__stype t;
} types[] = {{"uchar", RF__ST_U8},  {"int8", RF__ST_S8},   {"ushort", RF__ST_U16},
             {"short", RF__ST_S16}, {"uint", RF__ST_U32},  {"int", RF__ST_S32},
             {"float", RF__ST_F32}, {"double", RF__ST_F64}};
#define NTYPES (sizeof types / sizeof types[0])

static const int64_t DIMS[3] = {5, 4, 3};
static const double SP[3] = {0.5, 0.75, 2.0};

/* The values as text, %.17g, rows of 5 per line (sep between values). */
static char *ascii_text(const double *v, size_t n, const char *sep) {
  char *t = malloc(n * 40 + 1), *p = t;
  assert_non_null(t);
  for (size_t i = 0; i < n; i++)
    p += sprintf(p, "%.17g%s", v[i], (i + 1) % 5 == 0 ? "\n" : sep);
  return t;
}

static void check(const char *path, rf__stype t, const double *v) {
  double e[60];
  for (int i = 0; i < 60; i++) e[i] = fu_dtype(t) == RF_DTYPE_FLOAT32 ? (double)(float)v[i] : v[i];
  rf_volume *a = rft_read_ok(path, NULL), *r = fu_raw_ref(DIMS, SP, fu_dtype(t), e);
  fu_same_volume(a, r);
  rf_volume_close(&a);
  rf_volume_close(&r);
}

static void test_types(void **state) {
  (void)state;
  static const char *const seps[] = {" ", "\t ", ", ", "\n"};
  char h[512];
  double v[60];
  for (size_t i = 0; i < NTYPES; i++) {
    fu_values(types[i].t, 60, v);
    if (types[i].t == RF__ST_F64) v[1] = -2e38; /* fits float32 */
    char *text = ascii_text(v, 60, seps[i % 4]);
    snprintf(h, sizeof h, "NRRD0004\n# Complete NRRD file format specification at:\n"
             "type: %s\ndimension: 3\nspace: left-posterior-superior\nsizes: 5 4 3\n"
             "space directions: (0.5,0,0) (0,0.75,0) (0,0,2)\nkinds: domain domain domain\n"
             "encoding: ascii\nspace origin: (0,0,0)\n\n", types[i].name);
    rft_write(rft_path("a.nrrd"), h, strlen(h), text, strlen(text));
    check(rft_path("a.nrrd"), types[i].t, v);
    snprintf(h, sizeof h, "NRRD0005\ntype: %s\ndimension: 3\nsizes: 5 4 3\nspacings: 0.5 0.75 2\n"
             "encoding: text\nline skip: 1\ndata file: a.txt\n", types[i].name);
    rft_write(rft_path("a.nhdr"), h, strlen(h), NULL, 0);
    rft_write(rft_path("a.txt"), "some title line\n", 16, text, strlen(text));
    check(rft_path("a.nhdr"), types[i].t, v);
    free(text);
  }
}

static void test_errors(void **state) {
  (void)state;
  static const struct {
    const char *name, *type, *data;
    rf_status want;
    const char *word;
  } cases[] = {
      {"few.nrrd", "uchar", "1 2 3 4 5 6 7 8 9 10 11", RF_ETRUNC, "ends after 11 of 12 values"},
      {"nan.nrrd", "uchar", "1 2 3 4 5 six 7 8 9 10 11 12", RF_EFORMAT, "value 5 'six'"},
      {"big.nrrd", "uchar", "1 2 3 4 5 6 7 8 9 10 11 256", RF_ERANGE, "value 11 '256' does not fit type uint8"},
      {"neg.nrrd", "ushort", "1 2 -3 4 5 6 7 8 9 10 11 12", RF_ERANGE, "'-3' does not fit type uint16"},
      {"frac.nrrd", "short", "1 2 3.5 4 5 6 7 8 9 10 11 12", RF_ERANGE, "'3.5' does not fit type int16"},
      {"i8.nrrd", "int8", "1 2 3 4 -129 6 7 8 9 10 11 12", RF_ERANGE, "'-129' does not fit type int8"},
      {"f32.nrrd", "float", "1 2 3 4 5 1e39 7 8 9 10 11 12", RF_ERANGE, "'1e39' does not fit type float32"},
      {"f64.nrrd", "double", "1 2 3 4 5 1e39 7 8 9 10 11 12", RF_ERANGE,
       "'1e39' is outside the float32 range"},
      {"tiny.nrrd", "uchar", "1 2", RF_ETRUNC, "cannot hold 12 values"},
  };
  char h[256];
  for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
    snprintf(h, sizeof h, "NRRD0004\ntype: %s\ndimension: 3\nsizes: 3 2 2\nencoding: ascii\n\n",
             cases[i].type);
    rft_write(rft_path(cases[i].name), h, strlen(h), cases[i].data, strlen(cases[i].data));
    rft_read_fails(rft_path(cases[i].name), NULL, cases[i].want, cases[i].word);
  }
  char longv[400];
  memset(longv, '1', sizeof longv);
  snprintf(h, sizeof h, "NRRD0004\ntype: double\ndimension: 3\nsizes: 3 2 2\nencoding: ascii\n\n");
  rft_write(rft_path("long.nrrd"), h, strlen(h), longv, sizeof longv);
  rft_read_fails(rft_path("long.nrrd"), NULL, RF_EFORMAT, "longer than 127 characters");
}

static void test_mutations(void **state) {
  (void)state;
  unsigned char file[2048];
  double v[12];
  fu_values(RF__ST_S16, 12, v);
  const char *h = "NRRD0004\ntype: short\ndimension: 3\nsizes: 3 2 2\nencoding: ascii\n\n";
  char *text = ascii_text(v, 12, " ");
  size_t hn = strlen(h), tn = strlen(text);
  memcpy(file, h, hn);
  memcpy(file + hn, text, tn);
  free(text);
  fu_mutations("m.nrrd", file, hn + tn, 1, 2000);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_types),
      cmocka_unit_test(test_errors),
      cmocka_unit_test(test_mutations),
  };
  return cmocka_run_group_tests(tests, rft_setup, rft_teardown);
}
