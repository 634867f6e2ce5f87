/* RayFront: parallel, out-of-core volume ray casting with an advancing
 * ray-front (Law & Yagel). The umbrella header. */
#ifndef RAYFRONT_H
#define RAYFRONT_H

#include "rayfront/export.h"
#include "rayfront/status.h"
#include "rayfront/volume.h"
#include "rayfront/grid.h"
#include "rayfront/tf.h"
#include "rayfront/view.h"
#include "rayfront/image.h"
#include "rayfront/output.h"
#include "rayfront/stats.h"
#include "rayfront/provider.h"
#include "rayfront/render.h"
#include "rayfront/gen.h"
#include "rayfront/store.h"
#include "rayfront/renderer.h"

#define RF_VERSION_STRING "0.2.0"

#endif
