/* rf-render's command-line parser: argv -> rf_render_opts.
 *
 * It depends on nothing of the engine but the types (and rf_tf_parse to
 * check --tf), so tests compile it on its own.
 */
#ifndef RF_TOOLS_ARGS_H
#define RF_TOOLS_ARGS_H

#include <stdio.h>

#include "render_opts.h"

/* rf_args_parse's answer when the program should go on and render. */
#define RF_ARGS_RUN (-1)

/* Fill o with rf-render's defaults: engine (normally from
 * rf_render_settings_default, read only during the call) with the tool's
 * own defaults applied on top (cell 16, cache 64, workers = online cores,
 * stripe 8, seed 1, rayfront, parallel, azimuth 30, elevation 20, zoom 1,
 * fov 30, 1 frame, rotate 1, frames-per-phase auto, 256x256, step 0.5,
 * tf ramp:0.1,0.9,1, provider shm). */
void rf_args_defaults(rf_render_opts *o, const rf_render_settings *engine);

/* Parse argv[1..argc) into o (filled by rf_args_defaults first). Strings in
 * o point into argv. Returns RF_ARGS_RUN to render, or an exit code: 0 after
 * --help / --version / --list-presets (printed on out), 2 after a bad command line (one line
 * "rf-render: --opt: ..." on err). */
int rf_args_parse(rf_render_opts *o, int argc, char **argv, FILE *out, FILE *err);

/* The --help text. */
void rf_args_usage(FILE *out);

/* The --list-presets text: every named tf with its description. */
void rf_args_list_presets(FILE *out);

/* The number of printf conversions in an output pattern if every one is
 * %d-style (%d, %i with flags, width <= 99, precision), -1 if any other
 * conversion appears. "%%" is a literal and does not count. */
int rf_args_pattern_ints(const char *pattern);

/* One option by its long name, as the command line gives it (another
 * program's parser, such as rf-view's, drives the same table): val is the
 * value, NULL for a flag. The action options (help, version, list-presets)
 * count as unknown here. Returns 0, or -1 with one line in err ("--name: ..."
 * or "unknown option '--name'"). Strings in o point into val. */
int rf_args_set(rf_render_opts *o, const char *name, const char *val, char *err, size_t errlen);

/* 1 if name is an option that takes no value, 0 if it takes one, -1 if there
 * is no such option (or it is an action: help, version, list-presets). */
int rf_args_is_flag(const char *name);

#endif
