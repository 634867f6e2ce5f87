/* The tools as users meet them with their own files: rf-render
 * --list-presets, a NIfTI / MetaImage volume with a ParaView preset rendered
 * to the same PNG as the raw voxels, and one exit-code convention across
 * rf-render and rf-gen (0 done, 1 failure while working, 2 bad command line,
 * always one "tool: ..." line on stderr). */
#include "formats_util.h"

/* Run TOOL ARGS (a shell fragment) from RF_TOOLS_DIR. */
static void run(const char *tool, const char *args, rft_outcome *r) {
  char cmd[4096];
  const char *dir = getenv("RF_TOOLS_DIR") ? getenv("RF_TOOLS_DIR") : "tools";
  snprintf(cmd, sizeof cmd, "cd '%s' && '%s/%s' %s >out.txt 2>err.txt", rft_dir, dir, tool, args);
  r->rc = rft_shell(cmd);
  rft_slurp(rft_path("out.txt"), r->out, sizeof r->out);
  rft_slurp(rft_path("err.txt"), r->err, sizeof r->err);
}

static void test_list_presets(void **state) {
  (void)state;
  rft_outcome r;
  run("rf-render", "--list-presets", &r);
  assert_int_equal(r.rc, 0);
  for (size_t i = 0; i < rf_tf_preset_count(); i++) {
    char line[64];
    snprintf(line, sizeof line, "%s ", rf_tf_preset_name(i));
    assert_non_null(strstr(r.out, line));
  }
  assert_non_null(strstr(r.out, "ParaView"));
  run("rf-render", "--help", &r);
  assert_int_equal(r.rc, 0);
  assert_non_null(strstr(r.out, "--list-presets"));
  assert_non_null(strstr(r.out, "NIfTI"));
  assert_non_null(strstr(r.out, "Exit status"));
}

static void cmp_files(const char *a, const char *b) {
  static char x[1 << 16], y[1 << 16];
  FILE *f = fopen(rft_path(a), "rb"), *g = fopen(rft_path(b), "rb");
  assert_non_null(f);
  assert_non_null(g);
  size_t n = fread(x, 1, sizeof x, f), m = fread(y, 1, sizeof y, g);
  fclose(f), fclose(g);
  assert_true(n > 100 && n == m);
  assert_memory_equal(x, y, n);
}

/* The same voxels as raw, .nii.gz and .mha give the same PNG, with a
 * ParaView preset picked by name. */
static void test_render_formats(void **state) {
  (void)state;
  double v[16 * 12 * 10];
  size_t n = 16 * 12 * 10;
  for (size_t i = 0; i < n; i++) v[i] = (double)((i * 37) % 200) + (i % 16 > 4 && i % 16 < 12 ? 50 : 0);
  unsigned char *le = fu_encode(RF__ST_U16, v, n, 0), *be = fu_encode(RF__ST_U16, v, n, 1);
  rft_write(rft_path("v.raw"), le, 2 * n, NULL, 0);
  unsigned char h[352] = {0};
  static const int dim[] = {3, 16, 12, 10, 1, 1, 1, 1};
  fu_put(h, RF__ST_S32, 348, 1);
  for (int i = 0; i < 8; i++) fu_put(h + 40 + 2 * i, RF__ST_S16, dim[i], 1);
  fu_put(h + 70, RF__ST_S16, 512, 1), fu_put(h + 72, RF__ST_S16, 16, 1);
  for (int i = 0; i < 3; i++) fu_put(h + 80 + 4 * i, RF__ST_F32, 1.0, 1);
  fu_put(h + 108, RF__ST_F32, 352, 1);
  memcpy(h + 344, "n+1", 4);
  fu_write_gz(rft_path("v.nii.gz"), h, 352, be, 2 * n);
  const char *mh = "ObjectType = Image\nNDims = 3\nDimSize = 16 12 10\nElementType = MET_USHORT\n"
                   "ElementByteOrderMSB = True\nElementDataFile = LOCAL\n";
  rft_write(rft_path("v.mha"), mh, strlen(mh), be, 2 * n);
  free(le), free(be);
  FILE *f = fopen(rft_path("pv.json"), "w");
  fputs("[{\"Name\": \"Other\", \"RGBPoints\": [0, 0, 0, 0]},\n"
        " {\"Name\": \"Warm\", \"ColorSpace\": \"Lab\", \"RGBPoints\": [0, 0, 0, 1, 250, 1, 0.5, 0],"
        " \"Points\": [0, 0, 0.5, 0, 60, 0, 0.5, 0, 250, 0.4, 0.5, 0]}]\n", f);
  fclose(f);
  const char *common = "--tf=pv.json#Warm --size=40 --workers=2 --cell=4 --quiet";
  char args[1024];
  rft_outcome r;
  snprintf(args, sizeof args, "--volume=v.raw --dims=16,12,10 --dtype=uint16 %s --output=raw.png", common);
  run("rf-render", args, &r);
  if (r.rc) print_error("%s\n", r.err);
  assert_int_equal(r.rc, 0);
  snprintf(args, sizeof args, "--volume=v.nii.gz %s --output=nii.png", common);
  run("rf-render", args, &r);
  assert_int_equal(r.rc, 0);
  snprintf(args, sizeof args, "--volume=v.mha %s --output=mha.png", common);
  run("rf-render", args, &r);
  assert_int_equal(r.rc, 0);
  cmp_files("raw.png", "nii.png");
  cmp_files("raw.png", "mha.png");
}

/* One line "tool: ..." and the shared exit codes. */
static void test_exit_codes(void **state) {
  (void)state;
  static const struct {
    const char *tool, *args;
    int rc;
    const char *word;
  } cases[] = {
      {"rf-render", "--volume=absent.nii", 1, "absent.nii: no such file"},
      {"rf-render", "--volume=v.mha --tf=pv.json#Nope --quiet", 2, "no preset named 'Nope'"},
      {"rf-render", "--volume=v.mha --bogus", 2, "unknown option"},
      {"rf-render", "--volume=bad.nii --quiet", 1, "bad.nii: file ends after 45 of the 348"},
      {"rf-gen", "head --bogus -o x.nrrd", 2, "unknown option"},
      {"rf-gen", "head --size=8 -o no/dir/x.nrrd", 1, "x.nrrd"},
  };
  rft_write(rft_path("bad.nii"), "not a nifti file at all, but long enough? no.", 45, NULL, 0);
  for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
    rft_outcome r;
    char prefix[32];
    run(cases[i].tool, cases[i].args, &r);
    snprintf(prefix, sizeof prefix, "%s: ", cases[i].tool);
    if (r.rc != cases[i].rc || !strstr(r.err, cases[i].word))
      print_error("%s %s: rc %d '%s'\n", cases[i].tool, cases[i].args, r.rc, r.err);
    assert_int_equal(r.rc, cases[i].rc);
    assert_non_null(strstr(r.err, cases[i].word));
    assert_int_equal(strncmp(r.err, prefix, strlen(prefix)), 0);
    assert_int_equal(strchr(r.err, '\n') - r.err, (long)strlen(r.err) - 1);
  }
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_list_presets),
      cmocka_unit_test(test_render_formats),
      cmocka_unit_test(test_exit_codes),
  };
  return cmocka_run_group_tests(tests, rft_setup, rft_teardown);
}
