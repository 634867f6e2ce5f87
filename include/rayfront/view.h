/* Views: the camera of one frame.
 *
 * The eye direction from the box centre C is
 *   p = (cos el * sin az, -cos el * cos az, sin el),  up = dp/d(el),
 * so az = el = 0 looks along +y with +x right and +z up. Parallel: a square
 * view plane of side |box diagonal| / zoom centred on C (for a non-square image
 * the longer side spans it). Perspective: the eye at C + p * dist, with dist
 * chosen so the box's bounding sphere fits the vertical field of view fov,
 * divided by zoom. Pixel (x, y) is the ray through the pixel centre; row 0 is
 * the top of the image.
 */
#ifndef RAYFRONT_VIEW_H
#define RAYFRONT_VIEW_H

#include "rayfront/export.h"
#include "rayfront/status.h"

#ifdef __cplusplus
extern "C" {
#endif

typedef enum rf_projection {
  RF_PROJECTION_PARALLEL = 0,
  RF_PROJECTION_PERSPECTIVE = 1
} rf_projection;

/* The perspective field of view, degrees: [RF_FOV_MIN, RF_FOV_MAX). Below a
 * thousandth of a degree the eye sits over 50000 box diagonals away and the
 * rays' sample indices and the eye's cell no longer fit their integers. */
#define RF_FOV_MIN 1e-3
#define RF_FOV_MAX 180.0

typedef struct rf_camera {
  rf_projection projection;
  double azimuth;    /* degrees */
  double elevation;  /* degrees, in (-90, 90) */
  double zoom;       /* > 0 */
  double fov;        /* degrees, in [RF_FOV_MIN, RF_FOV_MAX) (used by perspective) */
} rf_camera;

RF_API void rf_camera_default(rf_camera *c);
/* RF_ERANGE for non-finite values, zoom <= 0, |elevation| >= 90 or a fov
 * outside [RF_FOV_MIN, RF_FOV_MAX). */
RF_API rf_status rf_camera_check(const rf_camera *c);

#ifdef __cplusplus
}
#endif

#endif
