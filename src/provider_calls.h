/* The engine's only calls into a back-end: thin wrappers (provider.c) that
 * check the table's version and optional methods. */
#ifndef RAYFRONT_PROVIDER_CALLS_H
#define RAYFRONT_PROVIDER_CALLS_H

#include "rf_internal.h"

rf_status rf__prov_describe(rf_provider *p, rf_grid *g);
rf_status rf__prov_cell_ranges(rf_provider *p, float *lo, float *hi);
int rf__prov_is_home(rf_provider *p, int64_t cell);
/* Cells in the back-end's own type (docs/design.md, "Cells in their own
 * type"): a back-end whose table has cell_type, home_ref and fetch (version
 * 2) keeps its type and may hand out views; any other is served through the
 * version-1 float methods, as float32 packed cells. */
int rf__prov_native(const rf_provider *p);
/* The type of the cells the engine gets: *t. */
rf_status rf__prov_cell_type(rf_provider *p, rf_dtype *t);
/* A home cell as a view (valid until close). D: the grid's cell_dim. */
rf_status rf__prov_home_ref(rf_provider *p, int D, int64_t cell, rf_cell_ref *out);
/* Start loading req->cell (channel data, at req->level) into req->slot, req->buf
 * (req->buf_bytes) the engine's room for it; req must stay alive until the
 * slot is reported. req->ref then says where the cell is. */
rf_status rf__prov_fetch(rf_provider *p, int D, rf_cell_request *req);
rf_status rf__prov_poll(rf_provider *p, int *slots, int max, int *n);
rf_status rf__prov_wait(rf_provider *p, int *slots, int max, int *n);
void rf__prov_release(rf_provider *p, int slot);
rf_status rf__prov_finish(rf_provider *p);
rf_status rf__prov_counters(rf_provider *p, rf_provider_counters *out);
/* The element-wise sum of v[0, n) over the `workers` workers of a render,
 * in place (RF_PROVIDER_CTL_SUM_FLOATS); v NULL asks whether the back-end
 * can (RF_OK), cannot (RF_ENOTSUP), or has another number of workers
 * (RF_EINVAL). */
rf_status rf__prov_sum_floats(rf_provider *p, float *v, int64_t n, int workers);
/* Ready for another render (version 2, optional: RF_OK without it). */
rf_status rf__prov_restart(rf_provider *p);

#endif
