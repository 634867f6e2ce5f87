/* The cells a worker holds: its cache of C slots, which outlives a sweep
 * and, through an rf_cell_cache, a render. A slot is free, loading
 * (in flight), or holding a cell; the sweep pins the slots it still needs.
 * Eviction knows the future inside the sweep (the FTBL): a cell the sweep
 * will not use again goes first, least recently served first; only then a
 * cell it will use, the one it will use last. A held cell is never a load,
 * so the counters keep their meaning (docs/design.md, Counters). */
#include <stdlib.h>

#include "engine.h"

void rf__held_free(rf__held *h) {
  if (h->buf)
    for (int i = 0; i < h->C; i++) free(h->buf[i]);
  free(h->buf);
  free(h->req);
  free(h->state);
  free(h->cell);
  free(h->used);
  free(h->slot_of);
  memset(h, 0, sizeof *h);
}

void rf__held_flush(rf__held *h) {
  for (int i = 0; i < h->C; i++) {
    if (h->cell[i] >= 0) h->slot_of[h->cell[i]] = -1;
    h->cell[i] = -1;
    h->state[i] = RF__SLOT_FREE;
    h->used[i] = 0;
  }
}

rf_status rf__held_bind(rf__held *h, const rf_provider *prov, const rf_grid *g, int C,
                        rf_dtype t) {
  if (h->C == C && h->prov == prov && h->cells_total == g->cells_total &&
      h->cell_values == g->cell_values && h->dtype == t) {
    for (int i = 0; i < C; i++) /* a load cut short by a failure is not a cell */
      if (h->state[i] == RF__SLOT_INFLIGHT) {
        if (h->cell[i] >= 0) h->slot_of[h->cell[i]] = -1;
        h->cell[i] = -1;
        h->state[i] = RF__SLOT_FREE;
      }
    return RF_OK;
  }
  rf__held_free(h);
  h->C = C;
  h->prov = prov;
  h->cells_total = g->cells_total;
  h->cell_values = g->cell_values;
  h->dtype = t;
  if (rf__mul_size(g->cell_values, rf_dtype_size(t), &h->slot_bytes)) return RF_EOVERFLOW;
  h->buf = calloc((size_t)C, sizeof *h->buf);
  h->req = calloc((size_t)C, sizeof *h->req);
  h->state = calloc((size_t)C, sizeof *h->state);
  h->cell = malloc((size_t)C * sizeof *h->cell);
  h->used = calloc((size_t)C, sizeof *h->used);
  h->slot_of = malloc((size_t)g->cells_total * sizeof *h->slot_of);
  if (!h->buf || !h->req || !h->state || !h->cell || !h->used || !h->slot_of) {
    rf__held_free(h);
    return RF_ENOMEM;
  }
  for (int i = 0; i < C; i++) h->cell[i] = -1;
  for (int64_t c = 0; c < g->cells_total; c++) h->slot_of[c] = -1;
  return RF_OK;
}

rf_status rf__held_fetch(rf__held *h, rf_provider *prov, const rf_grid *g, int level, int slot,
                         int64_t c) {
  if (!h->buf[slot] && !(h->buf[slot] = malloc(h->slot_bytes))) return RF_ENOMEM;
  h->state[slot] = RF__SLOT_INFLIGHT;
  h->cell[slot] = c;
  h->slot_of[c] = slot;
  rf_cell_request *q = &h->req[slot];
  memset(q, 0, sizeof *q);
  q->cell = c;
  q->slot = slot;
  q->channel = RF_CHANNEL_DATA;
  q->level = level;
  q->buf = h->buf[slot];
  q->buf_bytes = h->slot_bytes;
  return rf__prov_fetch(prov, g->cell_dim, q);
}

int rf__held_count(const rf__held *h) {
  int n = 0;
  for (int i = 0; i < h->C; i++) n += h->state[i] != RF__SLOT_FREE;
  return n;
}

int rf__held_victim(const rf__held *h, const uint8_t *pinned, const int32_t *pos,
                    int64_t next) {
  int best = -1, late = -1;
  int64_t late_pos = -1;
  for (int i = 0; i < h->C; i++) {
    if (h->state[i] == RF__SLOT_FREE) return i;
    if (pinned[i]) continue;
    int64_t p = pos[h->cell[i]];
    if (p >= next) { /* the sweep will still use it, at FTBL position p */
      if (p > late_pos) late_pos = p, late = i;
    } else if (best < 0 || h->used[i] < h->used[best]) {
      best = i; /* done with (or never in) this sweep */
    }
  }
  return best >= 0 ? best : late;
}

/* ---- the public handle ---- */

struct rf_cell_cache {
  rf__held h;
  rf__light_keep light;
};

rf_status rf_cell_cache_open(rf_cell_cache **out) {
  if (!out) return RF_EINVAL;
  *out = calloc(1, sizeof **out);
  return *out ? RF_OK : RF_ENOMEM;
}

void rf_cell_cache_close(rf_cell_cache **c) {
  if (!c || !*c) return;
  rf__held_free(&(*c)->h);
  rf__light_keep_free(&(*c)->light);
  free(*c);
  *c = NULL;
}

int rf_cell_cache_cells(const rf_cell_cache *c) { return c ? rf__held_count(&c->h) : 0; }

rf__held *rf__cell_cache_held(rf_cell_cache *c) { return c ? &c->h : NULL; }

rf__light_keep *rf__cell_cache_light(rf_cell_cache *c) { return c ? &c->light : NULL; }
