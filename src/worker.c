/* The services every traversal of a worker shares: waiting for cell
 * arrivals (the time blocked is the worker's stall) and the phase hand-over
 * (on_phase); a finished ray's pixel (rf__write_pixel) and the progress
 * count (rf__progress) are inline in worker.h. */
#include <stdlib.h>

#include "engine.h"

rf_status rf__wait_arrivals(rf__worker *w, int *slots, int max, int *n) {
  rf_status s = rf__prov_poll(w->prov, slots, max, n);
  if (s != RF_OK || *n > 0) return s;
  double t0 = rf__now();
  s = rf__prov_wait(w->prov, slots, max, n);
  w->stall_s += rf__now() - t0;
  return s;
}

rf_status rf__phase_sync_init(rf__phase_sync *p, const rf_render_settings *s) {
  memset(p, 0, sizeof *p);
  p->s = s;
  p->workers = s->workers;
  p->done = rf__calloc((size_t)s->frames, sizeof *p->done);
  p->nframes = rf__calloc((size_t)s->frames, sizeof *p->nframes);
  p->phase = rf__calloc((size_t)s->frames, sizeof *p->phase);
  if (!p->done || !p->nframes || !p->phase) {
    rf__phase_sync_free(p);
    return RF_ENOMEM;
  }
  if (pthread_mutex_init(&p->lock, NULL) != 0) {
    rf__phase_sync_free(p);
    return RF_ETHREAD;
  }
  if (pthread_cond_init(&p->cond, NULL) != 0) {
    pthread_mutex_destroy(&p->lock);
    rf__phase_sync_free(p);
    return RF_ETHREAD;
  }
  p->workers = s->workers > 0 ? s->workers : 1;
  return RF_OK;
}

void rf__phase_sync_fail(rf__phase_sync *p) {
  pthread_mutex_lock(&p->lock);
  __atomic_store_n(&p->failed, 1, __ATOMIC_RELAXED);
  pthread_cond_broadcast(&p->cond);
  pthread_mutex_unlock(&p->lock);
}

void rf__phase_sync_free(rf__phase_sync *p) {
  if (p->done && p->nframes && p->phase && p->workers) {
    pthread_cond_destroy(&p->cond);
    pthread_mutex_destroy(&p->lock);
  }
  free(p->done);
  free(p->nframes);
  free(p->phase);
  memset(p, 0, sizeof *p);
}

rf_status rf__phase_begin(rf__worker *w, int f0, int nf) {
  w->px_frame = -1; /* the phase's frames may have new memory */
  return rf_image_hold_frames(w->img, f0, nf);
}

rf_status rf__phase_end(rf__worker *w, int phase, int f0, int nf) {
  if (f0 == 0) w->st->first_phase_s = rf__now() - w->t0;
  rf__phase_sync *p = w->psync;
  if (!p) return RF_OK;
  pthread_mutex_lock(&p->lock);
  p->done[f0]++;
  p->nframes[f0] = nf;
  p->phase[f0] = phase;
  while (!p->announcing && !p->failed && p->next < p->s->frames &&
         p->done[p->next] == p->workers) {
    int f = p->next;
    p->announcing = 1;
    pthread_mutex_unlock(&p->lock);
    int r = p->s->on_phase(p->s->user, p->phase[f], f, p->nframes[f]);
    pthread_mutex_lock(&p->lock);
    p->announcing = 0;
    if (r) __atomic_store_n(&p->failed, 1, __ATOMIC_RELAXED);
    else p->next = f + p->nframes[f];
    pthread_cond_broadcast(&p->cond);
  }
  while (!p->failed && p->next < f0) pthread_cond_wait(&p->cond, &p->lock);
  rf_status st = p->failed ? RF_EABORT : RF_OK;
  pthread_mutex_unlock(&p->lock);
  return st;
}

/* A ray-front phase keeps per ray: the ray, in a perspective view its own
 * direction record (a parallel view's rays share one per frame), two batch
 * pointers and a batch count, its marking cursor (one 64-byte line), its
 * list link and its live flag (rayfront.c, setup_rays). */
uint64_t rf_render_ray_bytes(void) {
  return sizeof(rf__ray) + sizeof(rf__raydir) + 2 * sizeof(rf__ray *) + sizeof(int) + 64 +
         sizeof(int32_t) + 1;
}
