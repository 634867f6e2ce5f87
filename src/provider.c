/* The provider seam: opening and closing provider instances, and the small
 * wrappers through which the engine (and only the engine) calls a back-end's
 * methods, checking the table's version and optional methods. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "engine.h"

struct rf_provider {
  const rf_provider_methods *m;
  void *state;
};

rf_status rf_provider_open(rf_provider **out, const rf_provider_methods *m, const void *config) {
  if (!out) return RF_EINVAL;
  *out = NULL;
  /* a version-2 table that serves cells in their own type needs no float request */
  int native = m && m->version >= 2 && m->cell_type && m->home_ref && m->fetch;
  if (!m || m->version < 1 || !m->open || !m->close || !m->describe || !m->is_home ||
      (!m->request && !native) || !m->poll || !m->wait)
    return RF_EINVAL;
  rf_provider *p = rf__calloc(1, sizeof *p);
  if (!p) return RF_ENOMEM;
  p->m = m;
  p->state = rf__calloc(1, m->state_size ? m->state_size : 1);
  if (!p->state) {
    free(p);
    return RF_ENOMEM;
  }
  rf_status s = m->open(p->state, config);
  if (s != RF_OK) {
    rf_provider_close(&p);
    return s;
  }
  *out = p;
  return RF_OK;
}

void rf_provider_close(rf_provider **pp) {
  if (!pp || !*pp) return;
  rf_provider *p = *pp;
  p->m->close(p->state);
  free(p->state);
  free(p);
  *pp = NULL;
}

const char *rf_provider_name(const rf_provider *p) { return p->m->name; }
void *rf_provider_state(rf_provider *p) { return p->state; }
const rf_provider_methods *rf_provider_get_methods(const rf_provider *p) { return p->m; }

rf_status rf__prov_describe(rf_provider *p, rf_grid *g) { return p->m->describe(p->state, g); }

rf_status rf__prov_cell_ranges(rf_provider *p, float *lo, float *hi) {
  if (!p->m->cell_ranges) return RF_ENOTSUP;
  return p->m->cell_ranges(p->state, lo, hi);
}

int rf__prov_is_home(rf_provider *p, int64_t cell) { return p->m->is_home(p->state, cell); }

rf_status rf__prov_poll(rf_provider *p, int *slots, int max, int *n) {
  *n = 0;
  return p->m->poll(p->state, slots, max, n);
}

rf_status rf__prov_wait(rf_provider *p, int *slots, int max, int *n) {
  *n = 0;
  rf_status s = p->m->wait(p->state, slots, max, n);
  if (s == RF_OK && *n < 1) s = RF_EPROVIDER;
  return s;
}

void rf__prov_release(rf_provider *p, int slot) {
  if (p->m->release) p->m->release(p->state, slot);
}

rf_status rf__prov_finish(rf_provider *p) {
  if (!p->m->finish) return RF_OK;
  return p->m->finish(p->state);
}

rf_status rf__prov_counters(rf_provider *p, rf_provider_counters *out) {
  memset(out, 0, sizeof *out);
  if (!p->m->counters) return RF_OK;
  return p->m->counters(p->state, out);
}

/* Version-2 methods a table may lack: the version says whether the member
 * exists at all, NULL whether the back-end implements it. */
#define RF__HAS_V2(p, fn) ((p)->m->version >= 2 && (p)->m->fn != NULL)

void rf_provider_last_error(rf_provider *p, char *buf, size_t len) {
  rf_provider_error e;
  if (!buf || len == 0) return;
  buf[0] = '\0';
  if (!p || !RF__HAS_V2(p, last_error)) return;
  memset(&e, 0, sizeof e);
  e.cell = e.offset = -1;
  if (p->m->last_error(p->state, &e) != RF_OK || e.status == RF_OK) return;
  e.message[sizeof e.message - 1] = '\0';
  snprintf(buf, len, "%s", e.message[0] ? e.message : rf_strerror(e.status));
}

rf_status rf_provider_control(rf_provider *p, int op, void *arg) {
  if (!p) return RF_EINVAL;
  if (!RF__HAS_V2(p, control)) return RF_ENOTSUP;
  return p->m->control(p->state, op, arg);
}

rf_status rf__prov_sum_floats(rf_provider *p, float *v, int64_t n, int workers) {
  if (!RF__HAS_V2(p, control)) return RF_ENOTSUP;
  rf_provider_sum sum = {.values = v, .n = v ? n : 0, .workers = workers};
  return p->m->control(p->state, RF_PROVIDER_CTL_SUM_FLOATS, &sum);
}

int rf__prov_native(const rf_provider *p) {
  return RF__HAS_V2(p, cell_type) && RF__HAS_V2(p, home_ref) && RF__HAS_V2(p, fetch);
}

rf_status rf__prov_cell_type(rf_provider *p, rf_dtype *t) {
  *t = RF_DTYPE_FLOAT32;
  if (!rf__prov_native(p)) return RF_OK;
  rf_status s = p->m->cell_type(p->state, t);
  if (s == RF_OK && rf_dtype_size(*t) == 0) s = RF_EPROVIDER;
  return s;
}

rf_status rf__prov_home_ref(rf_provider *p, int D, int64_t cell, rf_cell_ref *out) {
  memset(out, 0, sizeof *out);
  if (rf__prov_native(p)) {
    rf_status s = p->m->home_ref(p->state, cell, RF_CHANNEL_DATA, out);
    if (s == RF_OK && !out->data) s = RF_EPROVIDER;
    return s;
  }
  const float *data = NULL;
  if (!p->m->home_cell) return RF_EPROVIDER;
  rf_status s = p->m->home_cell(p->state, cell, &data);
  if (s == RF_OK) *out = rf__cell_packed(data, RF_DTYPE_FLOAT32, D);
  return s;
}

rf_status rf__prov_fetch(rf_provider *p, int D, rf_cell_request *req) {
  if (rf__prov_native(p)) {
    memset(&req->ref, 0, sizeof req->ref);
    return p->m->fetch(p->state, req);
  }
  if (req->level != 0) return RF_ENOTSUP; /* version 1 has level 0 alone */
  req->ref = rf__cell_packed(req->buf, RF_DTYPE_FLOAT32, D);
  return p->m->request(p->state, req->cell, req->slot, (float *)req->buf);
}

rf_status rf__prov_restart(rf_provider *p) {
  return RF__HAS_V2(p, restart) ? p->m->restart(p->state) : RF_OK;
}
