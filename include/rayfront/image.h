/* Images: the RGBA float frames a render produces, and PNG output.
 *
 * A frame is width*height pixels of 4 floats (r, g, b, a), row 0 at the top,
 * colour premultiplied (emission-absorption composited over black).
 *
 * Threads: distinct pixels of an image may be written by distinct threads.
 */
#ifndef RAYFRONT_IMAGE_H
#define RAYFRONT_IMAGE_H

#include <stddef.h>
#include <stdint.h>

#include "rayfront/export.h"
#include "rayfront/status.h"

#ifdef __cplusplus
extern "C" {
#endif

typedef struct rf_image rf_image;

/* Allocate frames zero-filled frames of width x height. *out is owned by the
 * caller. RF_EOVERFLOW if the size does not fit. */
RF_API rf_status rf_image_create(rf_image **out, int width, int height, int frames);
/* An image whose frames take memory only while held: rf_image_frame is NULL
 * for a frame until rf_image_hold_frames (zero-filled) and again after
 * rf_image_release_frames. A render into it holds each phase's frames as it
 * starts the phase; a caller writes them out when the phase is done
 * (rf_render_settings.on_phase) and releases them, so a long animation never
 * holds all its frames. Same RF_EOVERFLOW checks as rf_image_create. */
RF_API rf_status rf_image_create_streamed(rf_image **out, int width, int height, int frames);
/* Give frames [first, first + n) their memory if they have none (a plain
 * image: nothing to do). Several threads may hold the same frames at once.
 * RF_ENOMEM, RF_EINVAL for frames outside the image. */
RF_API rf_status rf_image_hold_frames(rf_image *img, int first, int n);
/* Free the memory of frames [first, first + n) of a streamed image (a plain
 * image keeps its frames). No thread may use them meanwhile. The image keeps
 * up to two released frames' memory until rf_image_close, for the next
 * holds (zero-filled again), so a long render touches fresh pages only for
 * its first frames. */
RF_API void rf_image_release_frames(rf_image *img, int first, int n);
RF_API void rf_image_close(rf_image **img);
RF_API int rf_image_width(const rf_image *img);
RF_API int rf_image_height(const rf_image *img);
RF_API int rf_image_frames(const rf_image *img);
/* The frame's width*height*4 floats; owned by the image (NULL for a frame
 * of a streamed image that is not held). */
RF_API float *rf_image_frame(rf_image *img, int frame);
RF_API const float *rf_image_cframe(const rf_image *img, int frame);

/* Write one frame as an 8-bit RGBA PNG: colour clamped to [0,1] and rounded,
 * alpha 255 (the colour is composited over black).
 * The file is written under a temporary name in the same directory and
 * renamed when complete, so a failure leaves nothing at path. */
RF_API rf_status rf_image_write_png(const rf_image *img, int frame, const char *path,
                                    char *errbuf, size_t errlen);

/* Same, from a bare RGBA float buffer. */
RF_API rf_status rf_rgba_write_png(const float *rgba, int width, int height,
                                   const char *path, char *errbuf, size_t errlen);

/* The PNG of rf_rgba_write_png in memory: the same bytes as the file it
 * writes for the same pixels. *png (free() it) and *len receive the encoded
 * image; on failure *png is NULL and errbuf has one line. */
RF_API rf_status rf_rgba_encode_png(const float *rgba, int width, int height,
                                    unsigned char **png, size_t *len, char *errbuf,
                                    size_t errlen);

/* The PNG writers' pixels without the file: pixels RGBA floats (a frame is
 * width*height of them) to 8-bit RGBA into out (4 bytes a pixel, caller's),
 * each colour clamp(v, 0, 1) * 255 rounded to nearest (NaN -> 0), alpha 255.
 * Bindings and viewers use it to show exactly what rf-render writes.
 * RF_EINVAL if rgba or out is NULL. Reads and writes nothing else, so
 * distinct threads may convert distinct buffers at once. */
RF_API rf_status rf_rgba_to_rgba8(const float *rgba, size_t pixels, uint8_t *out);

#ifdef __cplusplus
}
#endif

#endif
