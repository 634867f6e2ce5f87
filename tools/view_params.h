/* rf-view's parameters: which of rf-render's options a request may name, and
 * how a request's query becomes a render. A request's parameters are
 * rf-render's long option names, applied through rf-render's own option
 * table (args.c), so a value means in a request what it means on the
 * command line; flags are given as =1 or =0.
 *
 * Options that fix the volume and its cells (volume, provider, cell, cache,
 * workers, ...) are set when rf-view starts; a request that names one is
 * refused, as is one that names an option with no meaning for a single
 * returned frame (output, frames, ...), or a transfer function from a file:
 * a client never names a file.
 */
#ifndef RF_TOOLS_VIEW_PARAMS_H
#define RF_TOOLS_VIEW_PARAMS_H

#include <stddef.h>

#include "render_opts.h"

/* What a request may ask for at most. */
typedef struct view_limits {
  int max_size;          /* pixels per image side */
  double max_samples;    /* volume diagonal / step: bounds the samples per ray */
} view_limits;

/* Where a name belongs. */
typedef enum view_param_kind {
  VIEW_PARAM_UNKNOWN = 0,
  VIEW_PARAM_RENDER,   /* a render setting a request may give */
  VIEW_PARAM_FIXED,    /* fixed at start: rf-view's command line */
  VIEW_PARAM_CLI_ONLY, /* rf-render's, but not for a single returned frame */
  VIEW_PARAM_VIEWER    /* the viewer's own: token, client */
} view_param_kind;

view_param_kind view_param_classify(const char *name);

/* The render parameters, in the order the page and the equivalent command
 * list them; NULL past the last. */
const char *view_param_render_name(size_t i);
/* Options fixed at start; NULL past the last. */
const char *view_param_fixed_name(size_t i);

/* Apply one request parameter (name=value, value NUL-free, already
 * percent-decoded) to o. diag is the volume's world-space diagonal (for the
 * step bound). Returns 0 or -1 with one line in err. The viewer's own
 * parameters are accepted and ignored here. */
int view_param_apply(rf_render_opts *o, const view_limits *lim, double diag, const char *name,
                     const char *value, char *err, size_t errlen);

/* After every parameter: the settings the renderer takes from o (one frame,
 * the start's cache and workers). */
void view_params_finish(rf_render_opts *o);

/* Append s to buf (of cap bytes, NUL-terminated) quoted for a POSIX shell
 * if it needs quoting. Returns 0, or -1 if it does not fit. */
int view_shell_append(char *buf, size_t cap, const char *s);

#endif
