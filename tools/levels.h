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

#endif
