/* Resolution levels: the geometry of level l from level 0 (dims halved,
 * rounding up; spacing keeping the world box), how many levels a volume
 * gets, the 2x2x2 box filter that makes a plane of level l + 1 from two
 * planes of level l, and the choice of a level for a view (--level=auto).
 * The filter is the writer's; the rest serves the store, rf-render and the
 * Python binding alike, for stores and OME-Zarr multiscales.
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

#include "store/store_internal.h"

rf_status rf_level_info(const rf_volume_info *level0, int level, rf_volume_info *out) {
  if (!level0 || !out) return RF_EINVAL;
  if (level < 0 || level >= RF_STORE_MAX_LEVELS) return RF_ERANGE;
  *out = *level0;
  for (int a = 0; a < 3; a++) {
    int64_t d = level0->dims[a];
    for (int l = 0; l < level; l++) d = (d + 1) / 2;
    out->dims[a] = d;
    /* The box is dims x spacing: keep it. Exact when the axis halves evenly. */
    out->spacing[a] = level0->spacing[a] * ((double)level0->dims[a] / (double)d);
    if (!(out->spacing[a] >= RF_SPACING_MIN && out->spacing[a] <= RF_SPACING_MAX)) return RF_ERANGE;
  }
  return rf_volume_info_check(out) == RF_OK ? RF_OK : RF_ERANGE;
}

rf_status rf__level_grid(const rf_grid *g0, int level, rf_grid *out) {
  rf_volume_info i0, il;
  memset(&i0, 0, sizeof i0);
  for (int a = 0; a < 3; a++) {
    i0.dims[a] = g0->dims[a];
    i0.spacing[a] = g0->spacing[a];
  }
  i0.dtype = RF_DTYPE_UINT8; /* the geometry alone */
  rf_status st = rf_level_info(&i0, level, &il);
  return st != RF_OK ? st : rf_grid_init(out, &il, g0->cell);
}

static int64_t largest(const int64_t dims[3]) {
  int64_t m = dims[0];
  if (dims[1] > m) m = dims[1];
  if (dims[2] > m) m = dims[2];
  return m;
}

int rf_levels_auto(const int64_t dims[3], int cell) {
  int n = 1;
  if (!dims || cell < 1) return 1;
  for (int64_t m = largest(dims); m > cell && n < RF_STORE_MAX_LEVELS; m = (m + 1) / 2) n++;
  return n;
}

int rf_levels_max(const int64_t dims[3]) {
  int n = 1;
  if (!dims) return 1;
  for (int64_t m = largest(dims); m > 1 && n < RF_STORE_MAX_LEVELS; m = (m + 1) / 2) n++;
  return n;
}

double rf_pixel_footprint(const rf_camera *cam, const double extent[3], int width, int height) {
  double diag2 = 0;
  for (int a = 0; a < 3; a++) diag2 += extent[a] * extent[a];
  double diag = sqrt(diag2);
  if (cam->projection == RF_PROJECTION_PERSPECTIVE) {
    /* rf_view: the eye sits dist from the centre, and at that depth the
     * image's height spans 2 dist tan(fov / 2) / zoom. */
    double half = 0.5 * cam->fov * (3.14159265358979323846 / 180.0);
    double dist = 0.5 * diag / sin(half);
    return 2.0 * dist * tan(half) / cam->zoom / (double)height;
  }
  int side = width > height ? width : height;
  return diag / cam->zoom / (double)side;
}

int rf_level_pick(const rf_camera *cam, const double extent[3], int width, int height,
                  const double (*spacing)[3], int n) {
  if (!cam || !extent || !spacing || n < 1 || width < 1 || height < 1) return 0;
  double foot = rf_pixel_footprint(cam, extent, width, height) * (1.0 + 1e-9);
  int pick = 0;
  for (int l = 1; l < n; l++) {
    double v = fmax(spacing[l][0], fmax(spacing[l][1], spacing[l][2]));
    if (v <= foot) pick = l;
  }
  return pick;
}

/* ---- the box filter -------------------------------------------------- */

/* floor(s / 8) for any sign, then the +4 makes it round half up. */
static int64_t mean8(int64_t s) {
  s += 4;
  return s >= 0 ? s / 8 : -((-s + 7) / 8);
}

#define DOWN_INT(T)                                                                      \
  do {                                                                                   \
    const T *pa = (const T *)a, *pb = (const T *)b;                                      \
    T *po = (T *)out;                                                                    \
    for (int64_t j = 0; j < oy; j++) {                                                   \
      int64_t y0 = 2 * j, y1 = 2 * j + 1 < ny ? 2 * j + 1 : ny - 1;                      \
      for (int64_t i = 0; i < ox; i++) {                                                 \
        int64_t x0 = 2 * i, x1 = 2 * i + 1 < nx ? 2 * i + 1 : nx - 1;                    \
        int64_t s = (int64_t)pa[x0 + nx * y0] + pa[x1 + nx * y0] + pa[x0 + nx * y1] +    \
                    pa[x1 + nx * y1] + pb[x0 + nx * y0] + pb[x1 + nx * y0] +            \
                    pb[x0 + nx * y1] + pb[x1 + nx * y1];                                 \
        po[i + ox * j] = (T)mean8(s);                                                    \
      }                                                                                  \
    }                                                                                    \
  } while (0)

void rf__level_down(rf_dtype t, const void *a, const void *b, int64_t nx, int64_t ny,
                    void *out) {
  const int64_t ox = (nx + 1) / 2, oy = (ny + 1) / 2;
  switch (t) {
    case RF_DTYPE_UINT8: DOWN_INT(uint8_t); break;
    case RF_DTYPE_UINT16: DOWN_INT(uint16_t); break;
    case RF_DTYPE_INT16: DOWN_INT(int16_t); break;
    case RF_DTYPE_FLOAT32: {
      const float *pa = a, *pb = b;
      float *po = out;
      for (int64_t j = 0; j < oy; j++) {
        int64_t y0 = 2 * j, y1 = 2 * j + 1 < ny ? 2 * j + 1 : ny - 1;
        for (int64_t i = 0; i < ox; i++) {
          int64_t x0 = 2 * i, x1 = 2 * i + 1 < nx ? 2 * i + 1 : nx - 1;
          double s = (double)pa[x0 + nx * y0] + pa[x1 + nx * y0] + pa[x0 + nx * y1] +
                     pa[x1 + nx * y1] + pb[x0 + nx * y0] + pb[x1 + nx * y0] +
                     pb[x0 + nx * y1] + pb[x1 + nx * y1];
          po[i + ox * j] = (float)(s / 8.0);
        }
      }
      break;
    }
  }
}

rf_status rf__level_planes(rf_dtype t, const int64_t dims[3], rf__plane_get get,
                           rf__plane_put put, void *user) {
  const size_t vs = rf_dtype_size(t), plane = (size_t)dims[0] * (size_t)dims[1] * vs;
  unsigned char *a = rf__malloc(plane), *b = rf__malloc(plane),
                *o = rf__malloc((size_t)((dims[0] + 1) / 2) * (size_t)((dims[1] + 1) / 2) * vs);
  rf_status st = a && b && o ? RF_OK : RF_ENOMEM;
  for (int64_t k = 0; st == RF_OK && 2 * k < dims[2]; k++) {
    const int64_t z1 = 2 * k + 1 < dims[2] ? 2 * k + 1 : dims[2] - 1;
    get(user, 2 * k, a);
    get(user, z1, b);
    rf__level_down(t, a, b, dims[0], dims[1], o);
    put(user, k, o);
  }
  free(a);
  free(b);
  free(o);
  return st;
}

typedef struct contig {
  const unsigned char *in;
  unsigned char *out;
  size_t in_plane, out_plane;
} contig;

static void contig_get(void *u, int64_t z, void *buf) {
  contig *c = u;
  memcpy(buf, c->in + (size_t)z * c->in_plane, c->in_plane);
}

static void contig_put(void *u, int64_t z, const void *plane) {
  contig *c = u;
  memcpy(c->out + (size_t)z * c->out_plane, plane, c->out_plane);
}

rf_status rf_level_volume(rf_dtype t, const void *in, const int64_t dims[3], int levels,
                          void **out, int64_t out_dims[3]) {
  const size_t vs = rf_dtype_size(t);
  if (!in || !out || !out_dims || !dims || vs == 0 || levels < 0) return RF_EINVAL;
  *out = NULL;
  int64_t d[3];
  for (int a = 0; a < 3; a++) {
    if (dims[a] < 1) return RF_EINVAL;
    d[a] = dims[a];
  }
  size_t n = (size_t)(d[0] * d[1] * d[2]) * vs;
  unsigned char *cur = rf__malloc(n);
  if (!cur) return RF_ENOMEM;
  memcpy(cur, in, n);
  rf_status st = RF_OK;
  for (int l = 0; st == RF_OK && l < levels; l++) {
    const int64_t nd[3] = {(d[0] + 1) / 2, (d[1] + 1) / 2, (d[2] + 1) / 2};
    contig c = {cur, rf__malloc((size_t)(nd[0] * nd[1] * nd[2]) * vs),
                (size_t)(d[0] * d[1]) * vs, (size_t)(nd[0] * nd[1]) * vs};
    st = c.out ? rf__level_planes(t, d, contig_get, contig_put, &c) : RF_ENOMEM;
    free(cur);
    cur = c.out;
    for (int a = 0; a < 3; a++) d[a] = nd[a];
  }
  if (st != RF_OK) {
    free(cur);
    return st;
  }
  for (int a = 0; a < 3; a++) out_dims[a] = d[a];
  *out = cur;
  return RF_OK;
}

/* ---- the levels of an input ------------------------------------------ */

static int has_file(const char *dir, const char *name) {
  char p[4200];
  struct stat st;
  snprintf(p, sizeof p, "%s/%s", dir, name);
  return stat(p, &st) == 0;
}

/* 1 a store, 2 a Zarr directory, 0 anything else. A FIFO is never opened. */
static int input_kind(const char *path) {
  struct stat st;
  if (!path || stat(path, &st) != 0) return 0;
  if (S_ISDIR(st.st_mode))
    return has_file(path, ".zattrs") || has_file(path, ".zarray") || has_file(path, ".zgroup") ||
                   has_file(path, "zarr.json")
               ? 2
               : 0;
  unsigned char head[RF__STORE_MAGIC_LEN] = {0};
  FILE *f = S_ISREG(st.st_mode) ? fopen(path, "rb") : NULL;
  size_t n = f ? fread(head, 1, sizeof head, f) : 0;
  if (f) fclose(f);
  if (n == sizeof head && memcmp(head, RF__STORE_MAGIC, sizeof head) == 0) return 1;
  size_t len = strlen(path);
  return len > 4 && strcmp(path + len - 4, ".rfb") == 0;
}

int rf_input_may_have_levels(const char *path) { return input_kind(path) != 0; }

int rf_input_levels(const char *path, const rf_read_hints *hints, rf_volume_info *out, int max,
                    char *errbuf, size_t errlen) {
  int kind = input_kind(path), n = 0;
  if (max > 0) memset(out, 0, sizeof *out);
  if (kind == 1) {
    rf_store *d = NULL;
    rf_store_info in;
    if (rf__store_open_header(&d, path, errbuf, errlen) != RF_OK) return -1;
    rf_store_get_info(d, &in);
    for (int l = 0; l < in.levels && l < max; l++) {
      rf_store_level_info li;
      rf_store_get_level_info(d, l, &li);
      out[l].dtype = in.volume.dtype;
      memcpy(out[l].dims, li.dims, sizeof li.dims);
      memcpy(out[l].spacing, li.spacing, sizeof li.spacing);
    }
    rf_store_close(&d);
    return in.levels;
  }
  if (kind != 2) return 1;
  for (int l = 0; l < RF_STORE_MAX_LEVELS; l++) {
    rf_read_hints h;
    rf_volume_slabs *s = NULL;
    char e[1024];
    if (hints) h = *hints;
    else rf_read_hints_default(&h);
    h.level = l;
    if (rf_volume_slabs_open(path, &h, &s, e, sizeof e) != RF_OK) {
      if (l == 0) {
        rf__errf(errbuf, errlen, RF_EFORMAT, "%s", e);
        return -1;
      }
      break;
    }
    rf_volume_info in = *rf_volume_slabs_info(s);
    rf_volume_slabs_close(&s);
    /* A plain Zarr array ignores the level: level 1 the same as 0 means one. */
    if (l == 1 && max > 0 && memcmp(in.dims, out[0].dims, sizeof in.dims) == 0 &&
        memcmp(in.spacing, out[0].spacing, sizeof in.spacing) == 0)
      break;
    if (l < max) out[l] = in;
    n++;
  }
  return n;
}
