/* Images: frames of RGBA floats (row 0 at the top) and their PNG output.
 *
 * PNG files go through libpng's simplified png_image API (no setjmp) as 8-bit
 * RGBA, each colour channel clamp(v, 0, 1) * 255 rounded to nearest (NaN -> 0)
 * and alpha 255: the colour is already composited over black, so the picture
 * is opaque (a straight-alpha PNG of premultiplied colour would darken
 * twice in viewers that show transparency). The float frames keep alpha.
 * rf_rgba_to_rgba8 is that conversion on its own, shared by the writer and
 * anything that shows the pixels without a file.
 * Files are written crash-safe: a temporary beside the target, renamed when
 * complete, so a failed write leaves nothing at the path.
 */
#include <errno.h>
#include <math.h>
#include <png.h>
#include <stdatomic.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "rf_internal.h"

enum { RF__IMAGE_SPARES = 2 }; /* a phase held and the next (render.h, on_phase) */

struct rf_image {
  int width, height, frames;
  size_t frame_values; /* width * height * 4 */
  float *data;         /* every frame, or NULL for a streamed image */
  _Atomic(float *) *held; /* streamed: each frame's own memory, NULL until held */
  /* streamed: frames' memory released and kept for the next holds, so that
   * a render of many frames touches new pages only for its first ones
   * (a fresh allocation faults in every page during the render) */
  _Atomic(float *) spare[RF__IMAGE_SPARES];
};

/* A released frame's memory kept for reuse, or NULL. */
static float *take_spare(rf_image *img) {
  for (int i = 0; i < RF__IMAGE_SPARES; i++) {
    float *p = atomic_exchange(&img->spare[i], NULL);
    if (p) return p;
  }
  return NULL;
}

/* Keep p for reuse if there is room, else free it. */
static void give_spare(rf_image *img, float *p) {
  for (int i = 0; p && i < RF__IMAGE_SPARES; i++) {
    float *none = NULL;
    if (atomic_compare_exchange_strong(&img->spare[i], &none, p)) return;
  }
  free(p);
}

static rf_status image_new(rf_image **out, int width, int height, int frames, int streamed) {
  size_t px, vals, total, bytes;
  if (!out) return RF_EINVAL;
  *out = NULL;
  if (width < 1 || height < 1 || frames < 1) return RF_EINVAL;
  if (rf__mul_size((size_t)width, (size_t)height, &px) || rf__mul_size(px, 4, &vals) ||
      rf__mul_size(vals, (size_t)frames, &total) || rf__mul_size(total, sizeof(float), &bytes))
    return RF_EOVERFLOW;
  rf_image *img = rf__calloc(1, sizeof *img);
  if (!img) return RF_ENOMEM;
  for (int i = 0; i < RF__IMAGE_SPARES; i++) atomic_init(&img->spare[i], NULL);
  if (streamed) img->held = rf__calloc((size_t)frames, sizeof *img->held);
  else img->data = rf__calloc(total, sizeof(float));
  if (!img->data && !img->held) {
    free(img);
    return RF_ENOMEM;
  }
  img->width = width;
  img->height = height;
  img->frames = frames;
  img->frame_values = vals;
  *out = img;
  return RF_OK;
}

rf_status rf_image_create(rf_image **out, int width, int height, int frames) {
  return image_new(out, width, height, frames, 0);
}

rf_status rf_image_create_streamed(rf_image **out, int width, int height, int frames) {
  return image_new(out, width, height, frames, 1);
}

rf_status rf_image_hold_frames(rf_image *img, int first, int n) {
  if (!img || first < 0 || n < 0 || first > img->frames - n) return RF_EINVAL;
  for (int f = first; img->held && f < first + n; f++) {
    if (atomic_load(&img->held[f])) continue;
    float *p = take_spare(img), *none = NULL;
    if (p) memset(p, 0, img->frame_values * sizeof(float));
    else p = rf__calloc(img->frame_values, sizeof(float));
    if (!p) return RF_ENOMEM;
    if (!atomic_compare_exchange_strong(&img->held[f], &none, p)) give_spare(img, p); /* another's won */
  }
  return RF_OK;
}

void rf_image_release_frames(rf_image *img, int first, int n) {
  if (!img || !img->held || first < 0 || n < 0 || first > img->frames - n) return;
  for (int f = first; f < first + n; f++) give_spare(img, atomic_exchange(&img->held[f], NULL));
}

void rf_image_close(rf_image **img) {
  if (!img || !*img) return;
  if ((*img)->held) rf_image_release_frames(*img, 0, (*img)->frames);
  for (int i = 0; i < RF__IMAGE_SPARES; i++) free(atomic_exchange(&(*img)->spare[i], NULL));
  free((*img)->held);
  free((*img)->data);
  free(*img);
  *img = NULL;
}

int rf_image_width(const rf_image *img) { return img->width; }
int rf_image_height(const rf_image *img) { return img->height; }
int rf_image_frames(const rf_image *img) { return img->frames; }

float *rf_image_frame(rf_image *img, int frame) {
  if (!img || frame < 0 || frame >= img->frames) return NULL;
  if (img->held) return atomic_load_explicit(&img->held[frame], memory_order_acquire);
  return img->data + (size_t)frame * img->frame_values;
}

const float *rf_image_cframe(const rf_image *img, int frame) {
  return rf_image_frame((rf_image *)img, frame);
}

static png_byte to_byte(float v) {
  if (!(v > 0.0f)) return 0; /* also NaN */
  if (v >= 1.0f) return 255;
  return (png_byte)floor((double)v * 255.0 + 0.5);
}

rf_status rf_rgba_to_rgba8(const float *rgba, size_t pixels, uint8_t *out) {
  if (!rgba || !out) return RF_EINVAL;
  for (size_t p = 0; p < pixels; p++, rgba += 4, out += 4) {
    out[0] = to_byte(rgba[0]);
    out[1] = to_byte(rgba[1]);
    out[2] = to_byte(rgba[2]);
    out[3] = 255;
  }
  return RF_OK;
}

typedef struct png_job {
  const png_byte *px;
  int width, height;
  const char *path;
} png_job;

/* Write the 8-bit pixels to f through the simplified API (an rf__put_fn). */
/* libpng's simplified description of a width x height RGBA8 image. */
static void rgba_image(png_image *pi, int width, int height) {
  memset(pi, 0, sizeof *pi);
  pi->version = PNG_IMAGE_VERSION;
  pi->width = (png_uint_32)width;
  pi->height = (png_uint_32)height;
  pi->format = PNG_FORMAT_RGBA;
}

static rf_status png_put(FILE *f, void *ctx, char *errbuf, size_t errlen) {
  const png_job *j = ctx;
  const png_byte *px = j->px;
  int width = j->width, height = j->height;
  const char *path = j->path;
  png_image pi;
  rgba_image(&pi, width, height);
  int ok = png_image_write_to_stdio(&pi, f, 0, px, (png_int_32)width * 4, NULL);
  rf_status st = RF_OK;
  if (!ok) {
    /* libpng says only "Write Error": add the system's cause. */
    int e = errno, io = ferror(f) != 0;
    st = rf__errf(errbuf, errlen, RF_EWRITE, "%s: PNG write failed: %s%s%s", path, pi.message,
                  io ? ": " : "", io ? strerror(e) : "");
  }
  png_image_free(&pi);
  return st;
}

rf_status rf_rgba_write_png(const float *rgba, int width, int height, const char *path,
                            char *errbuf, size_t errlen) {
  size_t n;
  png_byte *px = NULL;
  rf_status st;
  if (!rgba || !path || !*path || width < 1 || height < 1)
    return rf__errf(errbuf, errlen, RF_EINVAL, "PNG output: bad arguments");
  /* The simplified API takes the row stride as a png_int_32. */
  if (width > INT32_MAX / 4 || rf__mul_size((size_t)width * 4, (size_t)height, &n))
    return rf__errf(errbuf, errlen, RF_EOVERFLOW, "%s: image %dx%d is too large", path, width,
                    height);
  if (!(px = rf__malloc(n))) return rf__errf(errbuf, errlen, RF_ENOMEM, "%s: out of memory", path);
  (void)rf_rgba_to_rgba8(rgba, n / 4, px);
  png_job job = {px, width, height, path};
  st = rf__write_atomic(path, png_put, &job, errbuf, errlen);
  free(px);
  return st;
}

rf_status rf_image_write_png(const rf_image *img, int frame, const char *path, char *errbuf,
                             size_t errlen) {
  const float *px = rf_image_cframe(img, frame);
  if (!px) return rf__errf(errbuf, errlen, RF_EINVAL, "PNG output: no frame %d", frame);
  return rf_rgba_write_png(px, img->width, img->height, path, errbuf, errlen);
}

rf_status rf_rgba_encode_png(const float *rgba, int width, int height, unsigned char **png,
                             size_t *len, char *errbuf, size_t errlen) {
  size_t n, cap;
  png_byte *px = NULL;
  unsigned char *buf = NULL;
  rf_status st = RF_OK;
  if (png) *png = NULL;
  if (len) *len = 0;
  if (!rgba || !png || !len || width < 1 || height < 1)
    return rf__errf(errbuf, errlen, RF_EINVAL, "PNG encode: bad arguments");
  if (width > INT32_MAX / 4 || rf__mul_size((size_t)width * 4, (size_t)height, &n))
    return rf__errf(errbuf, errlen, RF_EOVERFLOW, "PNG encode: image %dx%d is too large",
                    width, height);
  png_image pi;
  rgba_image(&pi, width, height);
  /* The worst case of the encoder: one pass, no second guess at the size. */
  cap = PNG_IMAGE_PNG_SIZE_MAX(pi);
  if (cap == 0 || cap < n)
    return rf__errf(errbuf, errlen, RF_EOVERFLOW, "PNG encode: image %dx%d is too large",
                    width, height);
  px = rf__malloc(n);
  buf = rf__malloc(cap);
  if (!px || !buf) {
    free(px);
    free(buf);
    return rf__errf(errbuf, errlen, RF_ENOMEM, "PNG encode: out of memory");
  }
  for (size_t i = 0; i < n; i++) px[i] = (i & 3) == 3 ? 255 : to_byte(rgba[i]);
  png_alloc_size_t size = cap;
  if (!png_image_write_to_memory(&pi, buf, &size, 0, px, (png_int_32)width * 4, NULL)) {
    st = rf__errf(errbuf, errlen, RF_EWRITE, "PNG encode failed: %s", pi.message);
    free(buf);
    buf = NULL;
  }
  png_image_free(&pi);
  free(px);
  if (st == RF_OK) {
    *png = buf;
    *len = (size_t)size;
  }
  return st;
}
