/* The shm back-end's registry entry: stream the volume plane by plane into
 * the shm's padded array (rf_shm_create_slabs), or copy a resident volume
 * into it, and give every worker a config on it. */
#include <stdlib.h>

#include "rf_internal.h"
#include "shm/rf_shm.h"

typedef struct shm_source {
  rf_shm *shm;
  rf_shm_config *cfg;
  const void **configs;
} shm_source;

static void shm_source_close(rf_source *src) {
  shm_source *p = src->impl;
  if (!p) return;
  rf_shm_close(&p->shm);
  free(p->cfg);
  free(p->configs);
  free(p);
  src->impl = NULL;
}

static rf_status shm_source_open(rf_source *out, const rf_source_settings *s, char *eb,
                                 size_t el) {
  shm_source *p = calloc(1, sizeof *p);
  out->impl = p;
  if (!p) return rf__errf(eb, el, RF_ENOMEM, "out of memory");
  if (eb && el) eb[0] = '\0';
  rf_status st = RF_OK;
  if (s->resident) {
    st = rf_shm_create(&p->shm, s->resident, s->cell, s->workers, s->seed);
    if (st != RF_OK)
      return rf__errf(eb, el, st, "%s: cannot hold in cells of %d voxels: %s",
                      s->volume ? s->volume : "the volume", s->cell, rf_strerror(st));
  } else {
    rf_volume_slabs *in = NULL;
    st = rf_volume_slabs_open(s->volume, &s->hints, &in, eb, el);
    if (st == RF_OK) st = rf_shm_create_slabs(&p->shm, in, s->cell, s->workers, s->seed, eb, el);
    rf_volume_slabs_close(&in);
    /* a store's pyramid can serve the light's coarser levels (shm.c) */
    if (st == RF_OK && rf_input_may_have_levels(s->volume))
      st = rf__shm_level_store(p->shm, s->volume, (int)s->hints.level);
    if (st != RF_OK) {
      if (eb && el && !eb[0]) rf__errf(eb, el, st, "%s: %s", s->volume, rf_strerror(st));
      return st;
    }
  }
  rf_shm_value_range(p->shm, &out->lo, &out->hi);
  p->cfg = calloc((size_t)s->workers, sizeof *p->cfg);
  p->configs = calloc((size_t)s->workers, sizeof *p->configs);
  if (!p->cfg || !p->configs) return rf__errf(eb, el, RF_ENOMEM, "out of memory");
  for (int w = 0; w < s->workers; w++) {
    p->cfg[w] = (rf_shm_config){p->shm, w};
    p->configs[w] = &p->cfg[w];
  }
  out->grid = *rf_shm_grid(p->shm);
  out->configs = p->configs;
  return RF_OK;
}

const rf_provider_entry rf__shm_entry = {
    .name = "shm",
    .summary = "the volume in memory, cut into cells once and shared by the worker threads",
    .methods = &rf_shm_methods,
    .source_open = shm_source_open,
    .source_close = shm_source_close,
};
