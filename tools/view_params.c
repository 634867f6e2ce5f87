/* rf-view's request parameters over rf-render's option table (args.c). */
#include "view_params.h"

#include <stdio.h>
#include <string.h>

#include "args.h"
#include "levels.h"

static const char *const render_names[] = {
    "azimuth", "elevation", "zoom", "projection", "fov", "size", "tf", "range", "shading",
    "light", "shadows", "shadow-res", "shadow-level", "step", "opacity-threshold", "no-skip",
    "traversal", "stripe", NULL};

static const char *const fixed_names[] = {"volume", "provider", "dims", "dtype", "spacing",
                                          "cell", "cache", "workers", "seed", "io-threads",
                                          "level", "channel", "time", "series", NULL};

static const char *const cli_only_names[] = {"frames", "rotate", "frames-per-phase",
                                             "output", "stats", "wave", "quiet", "latency",
                                             "bandwidth", "drop-cache", "help", "version",
                                             "list-presets", NULL};

static const char *const viewer_names[] = {"token", "client", NULL};

static int listed(const char *const *list, const char *name) {
  for (size_t i = 0; list[i]; i++)
    if (strcmp(list[i], name) == 0) return 1;
  return 0;
}

view_param_kind view_param_classify(const char *name) {
  if (listed(render_names, name)) return VIEW_PARAM_RENDER;
  if (listed(fixed_names, name)) return VIEW_PARAM_FIXED;
  if (listed(cli_only_names, name)) return VIEW_PARAM_CLI_ONLY;
  if (listed(viewer_names, name)) return VIEW_PARAM_VIEWER;
  return VIEW_PARAM_UNKNOWN;
}

const char *view_param_render_name(size_t i) {
  return i < sizeof render_names / sizeof render_names[0] ? render_names[i] : NULL;
}

const char *view_param_fixed_name(size_t i) {
  return i < sizeof fixed_names / sizeof fixed_names[0] ? fixed_names[i] : NULL;
}

/* A tf a client may name: a ramp or a preset, never a file. */
static int tf_allowed(const char *v) {
  if (strncmp(v, "ramp:", 5) == 0) return 1;
  for (size_t i = 0; i < rf_tf_preset_count(); i++)
    if (strcmp(v, rf_tf_preset_name(i)) == 0) return 1;
  return 0;
}

static void preset_list(char *buf, size_t cap) {
  buf[0] = '\0';
  for (size_t i = 0; i < rf_tf_preset_count(); i++) {
    size_t n = strlen(buf);
    snprintf(buf + n, cap - n, "%s%s", i ? ", " : "", rf_tf_preset_name(i));
  }
}

/* A flag as =1 or =0: 1 sets it as on the command line, 0 leaves the
 * setting as the command line does without it. */
static int apply_flag(rf_render_opts *o, const char *name, const char *value, char *err,
                      size_t errlen) {
  if (strcmp(value, "1") != 0 && strcmp(value, "0") != 0) {
    snprintf(err, errlen, "--%s: '%s' is not 1 or 0 (a flag)", name, value);
    return -1;
  }
  if (value[0] == '1') return rf_args_set(o, name, NULL, err, errlen);
  if (strcmp(name, "shading") == 0) o->settings.shading = 0;
  else if (strcmp(name, "no-skip") == 0) o->settings.skip_empty = 1;
  else if (strcmp(name, "shadows") == 0) o->settings.shadows = 0; /* the light stays */
  return 0;
}

int view_param_apply(rf_render_opts *o, const view_limits *lim, double diag, const char *name,
                     const char *value, char *err, size_t errlen) {
  switch (view_param_classify(name)) {
    case VIEW_PARAM_VIEWER:
      return 0;
    case VIEW_PARAM_FIXED:
      snprintf(err, errlen, "--%s is fixed when rf-view starts; a request cannot change it",
               name);
      return -1;
    case VIEW_PARAM_CLI_ONLY:
      snprintf(err, errlen, "--%s is rf-render's, not a viewer parameter: a request renders "
               "one frame and returns it", name);
      return -1;
    case VIEW_PARAM_UNKNOWN:
      snprintf(err, errlen, "unknown parameter '%s' (GET /info lists them)", name);
      return -1;
    case VIEW_PARAM_RENDER:
      break;
  }
  if (strlen(value) > 256) {
    snprintf(err, errlen, "--%s: the value is longer than 256 bytes", name);
    return -1;
  }
  if (rf_args_is_flag(name) == 1) return apply_flag(o, name, value, err, errlen);
  if (strcmp(name, "tf") == 0 && !tf_allowed(value)) {
    char presets[256];
    preset_list(presets, sizeof presets);
    snprintf(err, errlen, "--tf: '%s' is not ramp:A,B,K or a preset (%s): a request never "
             "names a file", value, presets);
    return -1;
  }
  if (rf_args_set(o, name, value, err, errlen) != 0) return -1;
  if (strcmp(name, "size") == 0 &&
      (o->settings.width > lim->max_size || o->settings.height > lim->max_size)) {
    snprintf(err, errlen, "--size: '%s' is larger than the viewer's limit of %d pixels a side "
             "(rf-view --max-size)", value, lim->max_size);
    return -1;
  }
  if (strcmp(name, "step") == 0 && diag / o->settings.step > lim->max_samples) {
    snprintf(err, errlen, "--step: '%s' is below the viewer's limit of %.6g (%.0f samples "
             "across the volume)", value, diag / lim->max_samples, lim->max_samples);
    return -1;
  }
  return 0;
}

void view_params_finish(rf_render_opts *o) {
  o->settings.frames = 1;
  o->settings.cache_cells = o->cache;
  o->settings.workers = o->workers;
  rf_tool_shadow_apply(o); /* a request's --shadow-res or --shadows */
}

int view_shell_append(char *buf, size_t cap, const char *s) {
  size_t n = strlen(buf);
  int plain = *s != '\0';
  for (const char *p = s; *p; p++)
    if (!strchr("abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789_./:,=+-%@", *p))
      plain = 0;
  if (plain) {
    if (n + strlen(s) + 1 > cap) return -1;
    memcpy(buf + n, s, strlen(s) + 1);
    return 0;
  }
  if (n + 1 >= cap) return -1;
  buf[n++] = '\'';
  for (const char *p = s; *p; p++) {
    const char *piece = *p == '\'' ? "'\\''" : NULL;
    size_t len = piece ? 4 : 1;
    if (n + len + 2 > cap) return -1;
    if (piece) memcpy(buf + n, piece, len);
    else buf[n] = *p;
    n += len;
  }
  buf[n++] = '\'';
  buf[n] = '\0';
  return 0;
}
