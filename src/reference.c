/* The unbricked reference caster: one ray at a time straight through the
 * whole volume with clamped voxel reads and no cells, no cache and no
 * skipping. It exists to prove that bricking changes nothing (invariant 2):
 * every other path must reproduce its pixels to the bit. */
#include <stdlib.h>

#include "engine.h"
#include "rayfront/store.h"

typedef struct refvol {
  const float *v;
  int64_t n[3];
} refvol;

static inline int64_t clampi(int64_t i, int64_t n) { return i < 0 ? 0 : i >= n ? n - 1 : i; }

static inline float ref_at(const refvol *rv, int64_t i, int64_t j, int64_t k) {
  i = clampi(i, rv->n[0]);
  j = clampi(j, rv->n[1]);
  k = clampi(k, rv->n[2]);
  return rv->v[i + rv->n[0] * (j + rv->n[1] * k)];
}

static void cast(const rf__ctx *x, const refvol *rv, rf__ray *r) {
  const int shading = x->s->shading;
  const float hx = (float)(0.5 * x->inv_sp[0]), hy = (float)(0.5 * x->inv_sp[1]),
              hz = (float)(0.5 * x->inv_sp[2]);
  int32_t kend = rf__kb(x, r->texit);
#define RF__REF_AT(i, j, k) ref_at(rv, (i), (j), (k))
  for (int32_t k = r->k; k < kend; k++) {
    int64_t idx[3];
    float f[3], v8[8], gx[8], gy[8], gz[8];
    rf__sample_coords(x, r, k, idx, f);
    RF__GATHER(RF__REF_AT, idx[0], idx[1], idx[2], v8, gx, gy, gz, shading, hx, hy, hz);
    if (rf__shade_composite(x, r, k, rf__trilerp(v8, f), shading ? gx : NULL, gy, gz, f, r->rgba))
      break;
  }
#undef RF__REF_AT
}

/* The light grid by plain marching: each node's segment straight through
 * the volume with clamped reads, the light sweep's operations in its order
 * (rf__light_start, the corner gather, rf__tf_alpha, T *= 1 - a, the same
 * stop), then the planes combined (rf__light_combine). */
static rf_status light_grid(const rf__ctx *x, const refvol *rv, uint16_t **out) {
  const int64_t nn = x->ln[0] * x->ln[1] * x->ln[2];
  uint16_t *grid = malloc((size_t)nn * sizeof *grid);
  float *seg = malloc((size_t)nn * sizeof *seg);
  if (!grid || !seg) {
    free(grid);
    free(seg);
    return RF_ENOMEM;
  }
  rf__raydir rd;
  rf__ray_dir(x, x->light_dir, &rd);
  int64_t id = 0, node[3];
#define RF__REF_AT(i, j, k) ref_at(rv, (i), (j), (k))
  for (node[2] = 0; node[2] < x->ln[2]; node[2]++)
    for (node[1] = 0; node[1] < x->ln[1]; node[1]++)
      for (node[0] = 0; node[0] < x->ln[0]; node[0]++, id++) {
        rf__ray r;
        float T = 1.0f;
        if (rf__light_start(x, &rd, node, &r)) {
          int32_t kend = rf__kb(x, r.texit);
          for (int32_t k = r.k; k < kend; k++) {
            int64_t idx[3];
            float f[3], v8[8];
            rf__sample_coords(x, &r, k, idx, f);
            RF__GATHER_VALUES(RF__REF_AT, idx[0], idx[1], idx[2], v8);
            T *= 1.0f - rf__tf_alpha(x, rf__trilerp(v8, f));
            if (T < RF__LIGHT_ZERO) break;
          }
        }
        seg[id] = T;
      }
#undef RF__REF_AT
  rf__light_combine(x, seg, grid);
  free(seg);
  *out = grid;
  return RF_OK;
}

static rf_status to_floats(const rf_volume *vol, float **out) {
  const rf_volume_info *in = rf_volume_get_info(vol);
  size_t n = (size_t)in->dims[0] * (size_t)in->dims[1] * (size_t)in->dims[2];
  float *f = malloc(n * sizeof *f);
  if (!f) return RF_ENOMEM;
  for (int64_t k = 0; k < in->dims[2]; k++)
    for (int64_t j = 0; j < in->dims[1]; j++)
      for (int64_t i = 0; i < in->dims[0]; i++)
        f[(size_t)i + (size_t)in->dims[0] * ((size_t)j + (size_t)in->dims[1] * (size_t)k)] =
            (float)rf_volume_value(vol, i, j, k);
  *out = f;
  return RF_OK;
}

/* Level L of a volume (the store's pyramid filter, L times), as floats. */
static rf_status level_floats(const rf_volume *vol, int L, float **out, int64_t dims[3]) {
  const rf_volume_info *in = rf_volume_get_info(vol);
  void *lv = NULL;
  rf_status st = rf_level_volume(in->dtype, rf_volume_cdata(vol), in->dims, L, &lv, dims);
  const size_t n = st == RF_OK ? (size_t)(dims[0] * dims[1] * dims[2]) : 0;
  float *f = st == RF_OK ? malloc(n * sizeof *f) : NULL;
  if (st == RF_OK && !f) st = RF_ENOMEM;
  for (size_t i = 0; st == RF_OK && i < n; i++) {
    switch (in->dtype) {
    case RF_DTYPE_UINT8: f[i] = ((const uint8_t *)lv)[i]; break;
    case RF_DTYPE_UINT16: f[i] = ((const uint16_t *)lv)[i]; break;
    case RF_DTYPE_INT16: f[i] = ((const int16_t *)lv)[i]; break;
    default: f[i] = ((const float *)lv)[i]; break;
    }
  }
  free(lv);
  *out = f;
  return st;
}

/* The light grid from level L > 0: a light context over that level's grid
 * and volume. */
static rf_status level_light_grid(const rf__ctx *x, const rf_volume *vol, uint16_t **out) {
  rf__ctx xl;
  rf_status st = rf__light_level_ctx(&xl, &x->g, x->s);
  if (st != RF_OK) return st;
  float *data = NULL;
  refvol rv = {NULL, {0, 0, 0}};
  if (st == RF_OK) st = level_floats(vol, x->s->shadow_level, &data, rv.n);
  rv.v = data;
  if (st == RF_OK) st = light_grid(&xl, &rv, out);
  free(data);
  rf__light_level_ctx_free(&xl);
  return st;
}

rf_status rf_render_reference(const rf_render_settings *s, const rf_volume *vol, rf_image *img) {
  if (!s || !vol || !img) return RF_EINVAL;
  rf_status st = rf_render_settings_check(s, NULL, 0);
  if (st != RF_OK) return st;
  rf__ctx x;
  memset(&x, 0, sizeof x);
  st = rf_grid_init(&x.g, rf_volume_get_info(vol), 16);
  if (st != RF_OK) return st;
  st = rf__ctx_init(&x, s); /* the engine's own set-up: same lights, same table */
  if (st != RF_OK) {
    free(x.half);
    return st;
  }
  refvol rv = {NULL, {x.g.dims[0], x.g.dims[1], x.g.dims[2]}};
  float *data = NULL;
  st = to_floats(vol, &data);
  rv.v = data;
  uint16_t *lgrid = NULL;
  if (st == RF_OK && s->shadows)
    st = s->shadow_level > 0 ? level_light_grid(&x, vol, &lgrid) : light_grid(&x, &rv, &lgrid);
  x.lgrid = lgrid;
  for (int f = 0; st == RF_OK && f < s->frames; f++) {
    rf_camera cam;
    rf__view v;
    rf__frame_camera(s, f, &cam);
    rf__view_setup(&v, &cam, &x.g, s->width, s->height);
    float *px = rf_image_frame(img, f);
    for (int y = 0; y < s->height; y++)
      for (int xx = 0; xx < s->width; xx++) {
        double o[3], d[3];
        rf__ray r;
        rf__raydir rd;
        rf__view_ray(&v, xx, y, o, d);
        int hit = rf__ray_start(&x, &r, &rd, o, d);
        r.frame = f; /* the frame's half vector */
        if (hit) cast(&x, &rv, &r);
        float *p = px + 4 * ((size_t)y * (size_t)s->width + (size_t)xx);
        for (int c = 0; c < 4; c++) p[c] = r.rgba[c];
      }
  }
  free(data);
  free(lgrid);
  free(x.half);
  return st;
}
