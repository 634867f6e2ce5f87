/* The engine's internal vocabulary, one header per concept: the provider
 * calls (provider_calls.h), views, rays, the cell walk and the render
 * context (ray.h), the FTBL (ftbl.h), a worker, its held cells and its
 * traversals (worker.h), and the sampling kernel shared by every traversal
 * and the reference caster (kernel.h). */
#ifndef RAYFRONT_ENGINE_H
#define RAYFRONT_ENGINE_H

#include "ftbl.h"
#include "kernel.h"
#include "provider_calls.h"
#include "ray.h"
#include "worker.h"

#endif
