/* Per-phase fetch accounting. Per phase and cell, the first load counts as
 * needed if a sample was taken in the cell this phase, else as wasted; later
 * loads are refetches. So fetches == cells_needed + wasted_fetches +
 * refetches by construction (docs/design.md, Counters). */
#include <stdlib.h>

#include "engine.h"

rf_status rf__tally_init(rf__tally *t, int64_t cells) {
  memset(t, 0, sizeof *t);
  t->loads = rf__calloc((size_t)cells, sizeof *t->loads);
  t->sampled = rf__calloc((size_t)cells, 1);
  t->touched = rf__malloc((size_t)cells * sizeof *t->touched);
  if (t->loads && t->sampled && t->touched) return RF_OK;
  rf__tally_free(t);
  return RF_ENOMEM;
}

void rf__tally_free(rf__tally *t) {
  free(t->loads);
  free(t->sampled);
  free(t->touched);
  memset(t, 0, sizeof *t);
}

static void touch(rf__tally *t, int64_t c) {
  if (t->loads[c] == 0 && !t->sampled[c]) t->touched[t->ntouched++] = (int32_t)c;
}

void rf__tally_load(rf__tally *t, int64_t c) {
  touch(t, c);
  t->loads[c]++;
}

void rf__tally_sampled(rf__tally *t, int64_t c) {
  if (t->sampled[c]) return;
  touch(t, c);
  t->sampled[c] = 1;
}

void rf__tally_phase_end(rf__tally *t, rf_worker_stats *st) {
  for (int64_t i = 0; i < t->ntouched; i++) {
    int32_t c = t->touched[i];
    if (t->loads[c] > 0) {
      if (t->sampled[c]) st->cells_needed++;
      else st->wasted_fetches++;
      st->refetches += t->loads[c] - 1;
    }
    t->loads[c] = 0;
    t->sampled[c] = 0;
  }
  t->ntouched = 0;
}
