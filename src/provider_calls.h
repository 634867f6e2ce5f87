/* The engine's only calls into a back-end: thin wrappers (provider.c) that
 * check the table's version and optional methods. */
#ifndef RAYFRONT_PROVIDER_CALLS_H
#define RAYFRONT_PROVIDER_CALLS_H

#include "rf_internal.h"

rf_status rf__prov_describe(rf_provider *p, rf_grid *g);
rf_status rf__prov_cell_ranges(rf_provider *p, float *lo, float *hi);
int rf__prov_is_home(rf_provider *p, int64_t cell);
rf_status rf__prov_home_cell(rf_provider *p, int64_t cell, const float **data);
rf_status rf__prov_request(rf_provider *p, int64_t cell, int slot, float *dst);
rf_status rf__prov_poll(rf_provider *p, int *slots, int max, int *n);
rf_status rf__prov_wait(rf_provider *p, int *slots, int max, int *n);
void rf__prov_release(rf_provider *p, int slot);
rf_status rf__prov_finish(rf_provider *p);
rf_status rf__prov_counters(rf_provider *p, rf_provider_counters *out);
/* Ready for another render (version 2, optional: RF_OK without it). */
rf_status rf__prov_restart(rf_provider *p);

#endif
