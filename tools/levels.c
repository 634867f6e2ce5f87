/* --level and the default --step (levels.h), over the library's
 * rf_input_levels: a store's levels come from its header, an OME-Zarr
 * multiscale's from each level's array header. */
#include "levels.h"

#include <math.h>
#include <stdio.h>
#include <string.h>

#include "paths.h"
#include "rayfront/store.h"

#define LINE 1200

rf_tool_input rf_tool_input_kind(const char *path) {
  return rf_input_may_have_levels(path) ? RF_TOOL_INPUT_LEVELS : RF_TOOL_INPUT_PLAIN;
}

static int fail(const char *tool, const char *line) {
  rf_tool_print(stderr, tool, line);
  return 1;
}

int rf_tool_resolve_level(rf_render_opts *o) { return rf_tool_resolve_level_as(o, "rf-render"); }

int rf_tool_resolve_level_as(rf_render_opts *o, const char *tool) {
  char err[LINE] = "", line[LINE + 200];
  rf_volume_info lv[RF_STORE_MAX_LEVELS];
  double sp[RF_STORE_MAX_LEVELS][3], extent[3];
  if (!rf_input_may_have_levels(o->volume)) {
    if (o->hints.level > 0) {
      snprintf(line, sizeof line,
               "--level=%d: %s has one resolution level (a brick store built with --levels, or "
               "an OME-Zarr multiscale, has more)", (int)o->hints.level, o->volume);
      return fail(tool, line);
    }
    return 0;
  }
  if (!o->level_auto && o->hints.level == 0) return 0; /* every input has a level 0 */
  int n = rf_input_levels(o->volume, &o->hints, lv, RF_STORE_MAX_LEVELS, err, sizeof err);
  if (n < 0) return fail(tool, err[0] ? err : "cannot read the input's levels");
  if (!o->level_auto) {
    if (o->hints.level >= n) {
      snprintf(line, sizeof line, "--level=%d: %s has %d level%s (0..%d)", (int)o->hints.level,
               o->volume, n, n == 1 ? "" : "s", n - 1);
      return fail(tool, line);
    }
    return 0;
  }
  if (n == 1) return 0;
  for (int l = 0; l < n; l++) memcpy(sp[l], lv[l].spacing, sizeof sp[l]);
  for (int a = 0; a < 3; a++) extent[a] = (double)lv[0].dims[a] * lv[0].spacing[a];
  o->hints.level = rf_level_pick(&o->settings.camera, extent, o->settings.width,
                                 o->settings.height, (const double(*)[3])sp, n);
  return 0;
}

void rf_tool_shadow_levels(rf_render_opts *o, const rf_grid *g) {
  if (!o->shadow_level_auto || !g) return;
  const int want = rf_shadow_level_for(g->dims);
  int below = RF_SHADOW_LEVEL_MAX;
  if (strcmp(o->provider, "mpi") == 0) { /* each rank makes it from its cells: 2^L | E */
    below = 0;
    while (below < RF_SHADOW_LEVEL_MAX && g->cell % (2 << below) == 0) below++;
  } else if (strcmp(o->provider, "disk") == 0) {
    rf_volume_info lv[RF_STORE_MAX_LEVELS];
    int n = rf_input_levels(o->volume, &o->hints, lv, RF_STORE_MAX_LEVELS, NULL, 0);
    below = n > 0 ? n - 1 - (int)o->hints.level : 0;
  }
  o->shadow_level_want = want;
  o->shadow_level_cap = below < 0 ? 0 : below < want ? below : want;
  rf_tool_shadow_apply(o);
}

void rf_tool_shadow_apply(rf_render_opts *o) {
  if (!o->shadow_level_auto) return;
  if (!o->shadow_res_given) o->settings.shadow_res = RF_SHADOW_RES_DEFAULT << o->shadow_level_want;
  int L = o->settings.shadows ? o->shadow_level_cap : 0;
  const int R = o->settings.shadow_res > 0 ? o->settings.shadow_res : RF_SHADOW_RES_DEFAULT;
  while (L > 0 && R % (1 << L) != 0) L--;
  o->settings.shadow_level = L;
}

void rf_tool_default_step(rf_render_opts *o, const rf_grid *g) {
  if (o->step_given || !g) return;
  double m = fmin(g->spacing[0], fmin(g->spacing[1], g->spacing[2]));
  o->settings.step = 0.5 * m;
}
