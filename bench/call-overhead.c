/* call-overhead-bench: the C side of the Python binding's per-call overhead
 * (bench/call_overhead.py runs it interleaved with rayfront.Renderer.render).
 *
 *   call-overhead-bench [SIZE] [WORKERS]
 *
 * The head phantom (128^3) cut into cells once through rf_renderer (shm,
 * WORKERS workers, 2), the "head" preset prepared once; then for every line
 * on stdin, an azimuth in degrees, one shaded SIZE^2 frame (256), answered
 * by one line: the seconds of rf_renderer_render alone, of that plus
 * rf_rgba_to_rgba8 into a caller's buffer (what a binding hands back), and
 * the process CPU seconds of the render (all threads). So
 * the caller can interleave single C renders with its own.
 */
#include <stdio.h>
#include <stdlib.h>
#include <time.h>

#include "rayfront/rayfront.h"

static double clock_s(clockid_t id) {
  struct timespec ts;
  clock_gettime(id, &ts);
  return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}
static double now(void) { return clock_s(CLOCK_MONOTONIC); }
static double cpu(void) { return clock_s(CLOCK_PROCESS_CPUTIME_ID); }

static int fail(const char *what, rf_status st, const char *line) {
  fprintf(stderr, "call-overhead-bench: %s: %s\n", what, line && line[0] ? line : rf_strerror(st));
  return 1;
}

int main(int argc, char **argv) {
  int size = argc > 1 ? atoi(argv[1]) : 256, workers = argc > 2 ? atoi(argv[2]) : 2;
  if (size < 1 || size > 16384 || workers < 1) {
    fprintf(stderr, "usage: call-overhead-bench [SIZE] [WORKERS] < azimuths\n");
    return 2;
  }
  char err[1024] = "";
  int64_t dims[3] = {128, 128, 128};
  rf_volume *vol = NULL;
  rf_renderer *r = NULL;
  rf_tf *tf = NULL;
  rf_image *img = NULL;
  rf_status st = rf_dataset_volume(RF_DATASET_HEAD, dims, &vol);
  if (st != RF_OK) return fail("head", st, NULL);
  rf_renderer_settings rs;
  rf_renderer_settings_default(&rs);
  rs.resident = vol;
  rs.workers = workers;
  if ((st = rf_renderer_open(&r, &rs, err, sizeof err)) != RF_OK) return fail("open", st, err);
  rf_volume_close(&vol);
  rf_render_settings s;
  rf_render_settings_default(&s);
  s.width = s.height = size;
  s.camera.azimuth = 30;
  s.camera.elevation = 20;
  s.shading = 1;
  s.workers = workers;
  if ((st = rf_tf_parse("head", &tf, err, sizeof err)) != RF_OK) return fail("tf", st, err);
  if ((st = rf_tf_prepare(tf, s.step)) != RF_OK) return fail("tf", st, NULL);
  s.tf = tf;
  if ((st = rf_image_create(&img, size, size, 1)) != RF_OK) return fail("image", st, NULL);
  unsigned char *px = malloc((size_t)size * (size_t)size * 4);
  if (!px) return fail("buffer", RF_ENOMEM, NULL);
  char line[64];
  while (fgets(line, sizeof line, stdin)) {
    s.camera.azimuth = atof(line);
    double c0 = cpu(), t0 = now();
    if ((st = rf_renderer_render(r, &s, img, NULL, err, sizeof err)) != RF_OK)
      return fail("render", st, err);
    double t1 = now(), c1 = cpu();
    rf_rgba_to_rgba8(rf_image_cframe(img, 0), (size_t)size * (size_t)size, px);
    double t2 = now();
    printf("%.9f %.9f %.9f\n", t1 - t0, t2 - t0, c1 - c0);
    fflush(stdout);
  }
  free(px);
  rf_image_close(&img);
  rf_tf_close(&tf);
  rf_renderer_close(&r);
  return 0;
}
