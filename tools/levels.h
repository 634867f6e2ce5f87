/* Resolution levels on rf-render's and rf-brick's command lines: what kind
 * of input has levels, --level=N checked against the input and --level=auto
 * resolved for the view, and the default --step (half the smallest voxel
 * spacing of the level rendered). */
#ifndef RF_TOOLS_LEVELS_H
#define RF_TOOLS_LEVELS_H

#include "render_opts.h"

typedef enum rf_tool_input {
  RF_TOOL_INPUT_PLAIN = 0,  /* one resolution level */
  RF_TOOL_INPUT_LEVELS = 1  /* a brick store or a Zarr directory: perhaps several */
} rf_tool_input;

rf_tool_input rf_tool_input_kind(const char *path);

/* Check --level against the input (one line "rf-render: --level=5: ... has 3
 * levels (0..2)" and 1 if it has fewer) and resolve --level=auto into
 * o->hints.level for o's camera and image size (rf_level_pick). 0 or 1. */
int rf_tool_resolve_level(rf_render_opts *o);
/* The same, its line on behalf of tool ("rf-view: --level=5: ..."). */
int rf_tool_resolve_level_as(rf_render_opts *o, const char *tool);

/* Without --step: o->settings.step = half the smallest spacing of g (the
 * grid of the level rendered). For spacing 1 that is 0.5, as always. */
void rf_tool_default_step(rf_render_opts *o, const rf_grid *g);

/* --shadow-level=auto (the default), once the grid rendered is known: the
 * light comes from level L, the first whose largest axis is at most 512
 * voxels (0 for volumes up to 512 a side, 2 at 2048), but no coarser than
 * the provider can serve (disk: the levels the store has below the one
 * rendered; mpi: those whose 2^L divides the cell edge; shm computes any),
 * and without --shadow-res the
 * light grid spacing is 4 x 2^L voxels (about 129 nodes a side). Then
 * rf_tool_shadow_apply. */
void rf_tool_shadow_levels(rf_render_opts *o, const rf_grid *g);
/* After the settings change (a viewer's request): the auto level again,
 * the coarsest of those above that --shadow-res is a multiple of 2^L of. */
void rf_tool_shadow_apply(rf_render_opts *o);

#endif
