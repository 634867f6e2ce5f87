/* rf-view's HTTP server (libmicrohttpd): the token and Host checks, the page,
 * GET /info and GET /render.png over one lasting renderer.
 *
 * Renders: every request renders on the one rf_renderer (which runs one
 * render at a time), with its own cancel flag. A request carrying the same
 * `client` as earlier ones still rendering or waiting cancels them; at most
 * max_renders are in progress or waiting, the others get 503.
 */
#ifndef RF_TOOLS_VIEW_HTTP_H
#define RF_TOOLS_VIEW_HTTP_H

#include <sys/socket.h>

#include "render_opts.h"
#include "view_params.h"

typedef struct view_config {
  const rf_render_opts *base;   /* the start's options (borrowed for the server's life) */
  rf_renderer *renderer;        /* borrowed */
  view_limits limits;
  int max_renders;              /* renders in progress or waiting */
  int max_connections;
  int timeout_s;                /* idle connection timeout */
  const char *command;          /* rf-render's start options, shell-quoted (borrowed) */
  struct sockaddr_storage addr; /* where to listen */
  socklen_t addr_len;
  int verbose;                  /* libmicrohttpd's own messages on stderr */
} view_config;

typedef struct view_server view_server;

/* Start serving (threads of libmicrohttpd). Returns 0, or -1 with one line
 * in err. */
int view_server_start(view_server **out, const view_config *cfg, char *err, size_t errlen);
/* The port bound (the one picked for port 0). */
int view_server_port(const view_server *s);
/* The token every request must carry (hex). */
const char *view_server_token(const view_server *s);
/* Cancel the renders, stop accepting, wait for the connections, free. */
void view_server_stop(view_server **s);

#endif
