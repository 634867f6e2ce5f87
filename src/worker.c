/* The services every traversal of a worker shares: waiting for cell
 * arrivals (the time blocked is the worker's stall), writing a finished
 * ray's pixel, and progress reports. */
#include "engine.h"

rf_status rf__wait_arrivals(rf__worker *w, int *slots, int max, int *n) {
  rf_status s = rf__prov_poll(w->prov, slots, max, n);
  if (s != RF_OK || *n > 0) return s;
  double t0 = rf__now();
  s = rf__prov_wait(w->prov, slots, max, n);
  w->stall_s += rf__now() - t0;
  return s;
}

void rf__write_pixel(rf__worker *w, const rf__ray *r) {
  float *px = rf_image_frame(w->img, r->frame) + 4 * (size_t)r->pixel;
  for (int c = 0; c < 4; c++) px[c] = r->rgba[c];
}

void rf__progress(rf__worker *w, uint64_t add) {
  const rf_render_settings *s = w->x.s;
  w->progress_done += add;
  if (s->on_progress && (w->progress_done % 4096 == 0 || w->progress_done == w->progress_total))
    s->on_progress(s->user, w->worker, w->progress_done, w->progress_total);
}
