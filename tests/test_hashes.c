/* The image hash matrix: a fixed set of renders across volumes, element
 * types, views (axis-aligned, 180/270 degrees, steep elevations), both
 * projections, shading and odd image sizes, each image's bits hashed and
 * compared with tests/data/image-hashes.txt. The table was captured once the
 * cell-face rule was exact (docs/design.md, Invariants); any later change to
 * the engine, the kernel or the cell storage must leave every line as it is.
 * Each image is also compared with the unbricked reference, so a changed
 * hash is a changed image, not a path that drifted alone.
 *
 * RF_WRITE_HASHES=FILE writes the table instead of checking it (only for a
 * deliberate change of the images, said in the commit). */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <cmocka.h>
#include <stdio.h>

#include "rf_internal.h"
#include "rf_test_util.h"

#define MAX_LINES 1024

typedef struct volume_case {
  const char *name;
  rf_volume *vol;
  const char *tf;
} volume_case;

static uint64_t image_hash(const rf_image *img) {
  uint64_t h = 1469598103934665603ull; /* FNV-1a, 64 bits */
  size_t n = (size_t)rf_image_width(img) * (size_t)rf_image_height(img) * 4 * sizeof(float);
  for (int f = 0; f < rf_image_frames(img); f++) {
    const unsigned char *p = (const unsigned char *)rf_image_cframe(img, f);
    for (size_t i = 0; i < n; i++) h = (h ^ p[i]) * 1099511628211ull;
  }
  return h;
}

static rf_volume *dataset(const char *name, int n) {
  rf_dataset d;
  rf_volume *v = NULL;
  const int64_t dims[3] = {n, n + 2, n - 3};
  if (rf_dataset_parse(name, &d) != RF_OK || rf_dataset_volume(d, dims, &v) != RF_OK) return NULL;
  return v;
}

/* One image of the matrix: its key, the shm render checked against the
 * reference, and its hash. */
static void one(FILE *out, char lines[][160], int *nlines, const volume_case *vc,
                rf_render_settings *s, int cell) {
  rf_tf *tf = NULL;
  double lo, hi;
  assert_int_equal(rf_tf_parse(vc->tf, &tf, NULL, 0), RF_OK);
  rf_volume_minmax(vc->vol, &lo, &hi);
  if (strncmp(vc->tf, "ramp", 4) == 0) rf_tf_set_range(tf, lo, hi);
  rf_tf_prepare(tf, s->step);
  s->tf = tf;
  rf_image *img = NULL, *ref = NULL;
  assert_int_equal(rft_render_shm(vc->vol, s, cell, &img, NULL, NULL), RF_OK);
  assert_int_equal(rf_image_create(&ref, s->width, s->height, s->frames), RF_OK);
  assert_int_equal(rf_render_reference(s, vc->vol, ref), RF_OK);
  char key[128];
  snprintf(key, sizeof key, "%s %s az%g el%g %s %s %dx%d cell%d", vc->name,
           rf_dtype_name(rf_volume_get_info(vc->vol)->dtype), s->camera.azimuth,
           s->camera.elevation,
           s->camera.projection == RF_PROJECTION_PERSPECTIVE ? "persp" : "par",
           s->shading ? "shaded" : "flat", s->width, s->height, cell);
  if (!rft_same_image(img, ref)) fail_msg("%s: the bricked image differs from the reference", key);
  snprintf(lines[*nlines], 160, "%016llx %s", (unsigned long long)image_hash(img), key);
  if (out) fprintf(out, "%s\n", lines[*nlines]);
  (*nlines)++;
  rf_image_close(&img);
  rf_image_close(&ref);
  rf_tf_close(&tf);
}

static void matrix(char lines[][160], int *n, FILE *out) {
  volume_case vols[] = {
      {"head", dataset("head", 33), "head"},
      {"spheres", dataset("spheres", 30), "spheres"},
      {"blob", rft_volume(29, 31, 27, RF_DTYPE_UINT8, 1.0), "ramp:0.1,0.8,0.6"},
      {"blob", rft_volume(29, 31, 27, RF_DTYPE_UINT16, 0.7), "ramp:0.1,0.8,0.6"},
      {"blob", rft_volume(29, 31, 27, RF_DTYPE_INT16, 1.3), "ramp:0.1,0.8,0.6"},
      {"blob", rft_volume(29, 31, 27, RF_DTYPE_FLOAT32, 1.0), "ramp:0.1,0.8,0.6"},
  };
  static const double views[][2] = {{0, 0},    {90, 15},   {180, -80}, {270, 89.5},
                                    {37, 21},  {180, 45},  {270, -45}, {300, -89.5}};
  *n = 0;
  for (size_t v = 0; v < sizeof vols / sizeof vols[0]; v++) {
    assert_non_null(vols[v].vol);
    for (size_t i = 0; i < sizeof views / sizeof views[0]; i++)
      for (int proj = 0; proj < 2; proj++)
        for (int shade = 0; shade < 2; shade++) {
          rf_render_settings s;
          rf_render_settings_default(&s);
          s.width = (i % 2) ? 33 : 40;
          s.height = (i % 2) ? 31 : 25;
          s.step = 0.5;
          s.workers = 2;
          s.stripe = 3;
          s.cache_cells = 6;
          s.camera.azimuth = views[i][0];
          s.camera.elevation = views[i][1];
          s.camera.projection = proj ? RF_PROJECTION_PERSPECTIVE : RF_PROJECTION_PARALLEL;
          s.shading = shade;
          one(out, lines, n, &vols[v], &s, (int)(4 << (i % 3)));
          assert_true(*n < MAX_LINES);
        }
    rf_volume_close(&vols[v].vol);
  }
}

static void test_hash_matrix(void **state) {
  (void)state;
  static char lines[MAX_LINES][160];
  int n = 0;
  const char *write = getenv("RF_WRITE_HASHES");
  if (write) {
    FILE *out = fopen(write, "w");
    assert_non_null(out);
    matrix(lines, &n, out);
    assert_int_equal(fclose(out), 0);
    return;
  }
  char path[4096], line[256];
  snprintf(path, sizeof path, "%s/data/image-hashes.txt", getenv("RF_TESTS_SRC"));
  matrix(lines, &n, NULL);
  FILE *in = fopen(path, "r");
  assert_non_null(in);
  int i = 0;
  while (fgets(line, sizeof line, in)) {
    line[strcspn(line, "\n")] = '\0';
    if (i >= n) fail_msg("%s: more lines than the matrix renders", path);
    if (strcmp(line, lines[i]) != 0) fail_msg("image changed:\n  want %s\n  got  %s", line, lines[i]);
    i++;
  }
  fclose(in);
  assert_int_equal(i, n);
}

int main(void) {
  const struct CMUnitTest tests[] = {cmocka_unit_test(test_hash_matrix)};
  return cmocka_run_group_tests(tests, NULL, NULL);
}
