/* rf-view's HTTP server over libmicrohttpd, one thread per connection (so a
 * render may block its request's thread), bounded in connections, renders
 * and image size.
 *
 * Every request: the Host header must name an IP literal or localhost with
 * the bound port (against DNS rebinding), an Origin header if any must be
 * that same origin, and the token must come in the query (?token=) or the
 * cookie that the page's first load sets. Then:
 *   GET /             the page (tools/rf-view/, embedded)
 *   GET /info         the volume, levels, providers, limits and defaults (JSON)
 *   GET /render.png   one frame: rf-render's long option names as parameters
 * Replies other than 200 carry one line of text saying why.
 */
#include "view_http.h"

#include <arpa/inet.h>
#include <errno.h>
#include <jansson.h>
#include <math.h>
#include <microhttpd.h>
#include <pthread.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>
#include <sys/random.h>
#include <time.h>

#include "output.h"
#include "view_assets.h"

#define TOKEN_BYTES 24
#define ERRLEN 768
#define MAX_PARAMS 64
#define CLIENT_MAX 64

typedef struct job {
  struct job *next;
  char client[CLIENT_MAX + 1];
  volatile int cancel;
} job;

struct view_server {
  view_config cfg;
  struct MHD_Daemon *d;
  int port;
  int ready; /* port and cookie_name are set (release/acquire) */
  char token[2 * TOKEN_BYTES + 1];
  char cookie_name[40];
  double diag;
  pthread_mutex_t lock;
  /* One render at a time (the renderer serialises them too); each render's
   * counters are its own (the renderer restarts its providers). */
  pthread_mutex_t render_lock;
  job *jobs; /* in progress or waiting, under lock */
  int njobs;
  int stopping;
  /* counters, under lock */
  unsigned long long renders, cancelled, busy, bad_requests, refused;
};

static double now_s(void) {
  struct timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static void count(view_server *sv, unsigned long long *c) {
  pthread_mutex_lock(&sv->lock);
  ++*c;
  pthread_mutex_unlock(&sv->lock);
}

/* ---- replies ---- */

static void common_headers(struct MHD_Response *r) {
  MHD_add_response_header(r, "Cache-Control", "no-store");
  MHD_add_response_header(r, "X-Content-Type-Options", "nosniff");
  MHD_add_response_header(r, "Referrer-Policy", "no-referrer");
  MHD_add_response_header(r, "X-Frame-Options", "DENY");
  MHD_add_response_header(r, "Cross-Origin-Resource-Policy", "same-origin");
}

/* data is copied unless owned (then freed by libmicrohttpd with free()). */
static enum MHD_Result reply(struct MHD_Connection *c, unsigned code, const char *type,
                             void *data, size_t len, int owned, const char *h1,
                             const char *v1) {
  struct MHD_Response *r = MHD_create_response_from_buffer(
      len, data, owned ? MHD_RESPMEM_MUST_FREE : MHD_RESPMEM_MUST_COPY);
  if (!r) {
    if (owned) free(data);
    return MHD_NO;
  }
  common_headers(r);
  MHD_add_response_header(r, "Content-Type", type);
  if (h1) MHD_add_response_header(r, h1, v1);
  enum MHD_Result ok = MHD_queue_response(c, code, r);
  MHD_destroy_response(r);
  return ok;
}

static enum MHD_Result reply_text(struct MHD_Connection *c, unsigned code, const char *fmt,
                                  ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 3, 4)))
#endif
    ;

static enum MHD_Result reply_text(struct MHD_Connection *c, unsigned code, const char *fmt,
                                  ...) {
  char line[ERRLEN + 64];
  va_list ap;
  va_start(ap, fmt);
  vsnprintf(line, sizeof line - 1, fmt, ap);
  va_end(ap);
  for (char *p = line; *p; p++) /* one line, whatever a value held */
    if ((unsigned char)*p < 0x20) *p = '?';
  strcat(line, "\n");
  const char *allow = code == MHD_HTTP_METHOD_NOT_ALLOWED ? "GET" : NULL;
  return reply(c, code, "text/plain; charset=utf-8", line, strlen(line), 0,
               allow ? "Allow" : NULL, allow);
}

static enum MHD_Result reply_json(struct MHD_Connection *c, json_t *j) {
  char *s = json_dumps(j, JSON_INDENT(1) | JSON_PRESERVE_ORDER);
  json_decref(j);
  if (!s) return reply_text(c, MHD_HTTP_INTERNAL_SERVER_ERROR, "out of memory");
  return reply(c, MHD_HTTP_OK, "application/json", s, strlen(s), 1, NULL, NULL);
}

/* ---- checks ---- */

/* Host: an IP literal (v4, or v6 in brackets) or localhost, then :port. */
static int host_ok(const view_server *sv, const char *host) {
  char name[128];
  const char *colon;
  if (!host) return 0;
  if (host[0] == '[') {
    const char *close = strchr(host, ']');
    if (!close || close[1] != ':') return 0;
    colon = close + 1;
  } else {
    colon = strrchr(host, ':');
    if (!colon) return 0;
  }
  size_t n = (size_t)(colon - host);
  if (n == 0 || n >= sizeof name) return 0;
  memcpy(name, host, n);
  name[n] = '\0';
  char *end;
  errno = 0;
  long port = strtol(colon + 1, &end, 10);
  if (*end || errno || colon[1] < '0' || colon[1] > '9' || port != sv->port) return 0;
  if (strcasecmp(name, "localhost") == 0) return 1;
  unsigned char buf[16];
  if (name[0] == '[') {
    name[n - 1] = '\0';
    return inet_pton(AF_INET6, name + 1, buf) == 1;
  }
  return inet_pton(AF_INET, name, buf) == 1;
}

static int token_eq(const char *a, const char *b) {
  size_t n = strlen(b);
  if (!a || strlen(a) != n) return 0;
  unsigned char d = 0;
  for (size_t i = 0; i < n; i++) d |= (unsigned char)(a[i] ^ b[i]);
  return d == 0;
}

/* 0 if the request may go on; else the reply was queued in *res. */
static int refuse(view_server *sv, struct MHD_Connection *c, int *from_query,
                  enum MHD_Result *res) {
  const char *host = MHD_lookup_connection_value(c, MHD_HEADER_KIND, MHD_HTTP_HEADER_HOST);
  if (!host_ok(sv, host)) {
    count(sv, &sv->refused);
    *res = reply_text(c, MHD_HTTP_FORBIDDEN,
                      "Host header '%s' is not localhost or an IP address with port %d",
                      host ? host : "(none)", sv->port);
    return 1;
  }
  const char *origin = MHD_lookup_connection_value(c, MHD_HEADER_KIND, "Origin");
  if (origin && (strncmp(origin, "http://", 7) != 0 || strcasecmp(origin + 7, host) != 0)) {
    count(sv, &sv->refused);
    *res = reply_text(c, MHD_HTTP_FORBIDDEN, "cross-origin request from '%s'", origin);
    return 1;
  }
  const char *site = MHD_lookup_connection_value(c, MHD_HEADER_KIND, "Sec-Fetch-Site");
  if (site && strcmp(site, "same-origin") != 0 && strcmp(site, "none") != 0) {
    count(sv, &sv->refused);
    *res = reply_text(c, MHD_HTTP_FORBIDDEN, "cross-site request (Sec-Fetch-Site: %s)", site);
    return 1;
  }
  const char *q = MHD_lookup_connection_value(c, MHD_GET_ARGUMENT_KIND, "token");
  const char *k = MHD_lookup_connection_value(c, MHD_COOKIE_KIND, sv->cookie_name);
  *from_query = q && token_eq(q, sv->token);
  if (!*from_query && !token_eq(k, sv->token)) {
    count(sv, &sv->refused);
    *res = reply_text(c, MHD_HTTP_FORBIDDEN, "%s",
                      q ? "wrong token" : "no token: open the URL rf-view printed");
    return 1;
  }
  return 0;
}

/* ---- the page ---- */

static enum MHD_Result serve_asset(view_server *sv, struct MHD_Connection *c, const char *url,
                                   int from_query) {
  if (strcmp(url, "/index.html") == 0) url = "/";
  for (const view_asset *a = view_assets; a->path; a++) {
    if (strcmp(a->path, url) != 0) continue;
    struct MHD_Response *r =
        MHD_create_response_from_buffer(a->size, (void *)a->data, MHD_RESPMEM_PERSISTENT);
    if (!r) return MHD_NO;
    common_headers(r);
    MHD_add_response_header(r, "Content-Type", a->type);
    MHD_add_response_header(r, "Content-Security-Policy",
                            "default-src 'self'; img-src 'self' blob:; connect-src 'self'; "
                            "object-src 'none'; base-uri 'none'; frame-ancestors 'none'");
    if (from_query) { /* the page's own requests then carry the cookie */
      char cookie[160];
      snprintf(cookie, sizeof cookie, "%s=%s; Path=/; HttpOnly; SameSite=Strict",
               sv->cookie_name, sv->token);
      MHD_add_response_header(r, "Set-Cookie", cookie);
    }
    enum MHD_Result ok = MHD_queue_response(c, MHD_HTTP_OK, r);
    MHD_destroy_response(r);
    return ok;
  }
  return reply_text(c, MHD_HTTP_NOT_FOUND, "no such page '%s' (try /, /info, /render.png)", url);
}

/* ---- /info ---- */

static json_t *dims3(const int64_t *d) {
  return json_pack("[III]", (json_int_t)d[0], (json_int_t)d[1], (json_int_t)d[2]);
}

static enum MHD_Result serve_info(view_server *sv, struct MHD_Connection *c) {
  const rf_render_opts *o = sv->cfg.base;
  const rf_render_settings *s = &o->settings;
  const rf_grid *g = rf_renderer_grid(sv->cfg.renderer);
  double lo, hi;
  char size[32];
  rf_renderer_value_range(sv->cfg.renderer, &lo, &hi);
  json_t *j = json_object();
  json_object_set_new(j, "version", json_string(RF_VERSION_STRING));
  json_object_set_new(j, "volume",
                      json_pack("{s:s, s:o, s:[fff], s:[ff], s:f}", "path", o->volume, "dims",
                                dims3(g->dims), "spacing", g->spacing[0], g->spacing[1],
                                g->spacing[2], "range", lo, hi, "diagonal", sv->diag));
  json_object_set_new(j, "cells",
                      json_pack("{s:i, s:i, s:[iii], s:I}", "edge", g->cell, "ghost", g->ghost,
                                "count", g->ncells[0], g->ncells[1], g->ncells[2], "total",
                                (json_int_t)g->cells_total));
  char what[64] = "full resolution";
  if (o->hints.level > 0)
    snprintf(what, sizeof what, "level %d of the input's pyramid", (int)o->hints.level);
  json_object_set_new(j, "levels",
                      json_pack("[{s:i, s:o, s:i, s:s}]", "level", (int)o->hints.level, "dims",
                                dims3(g->dims), "cell", g->cell, "what", what));
  json_object_set_new(j, "provider", json_string(rf_renderer_provider(sv->cfg.renderer)));
  json_t *provs = json_array();
  for (int i = 0; rf_provider_entry_at(i); i++) {
    const rf_provider_entry *e = rf_provider_entry_at(i);
    json_array_append_new(provs, json_pack("{s:s, s:s, s:b}", "name", e->name, "summary",
                                           e->summary ? e->summary : "", "in_process",
                                           e->methods && e->source_open));
  }
  json_object_set_new(j, "providers", provs);
  json_object_set_new(j, "start",
                      json_pack("{s:i, s:i, s:I, s:i}", "workers", o->workers, "cache",
                                o->cache, "seed", (json_int_t)s->seed, "io_threads",
                                o->io_threads));
  json_object_set_new(
      j, "limits",
      json_pack("{s:i, s:i, s:i, s:f, s:f, s:i}", "max_size", sv->cfg.limits.max_size,
                "max_renders", sv->cfg.max_renders, "max_connections",
                sv->cfg.max_connections, "max_samples", sv->cfg.limits.max_samples,
                "min_step", sv->diag / sv->cfg.limits.max_samples, "timeout_s",
                sv->cfg.timeout_s));
  if (s->width == s->height) snprintf(size, sizeof size, "%d", s->width);
  else snprintf(size, sizeof size, "%dx%d", s->width, s->height);
  char tbuf[32];
  snprintf(tbuf, sizeof tbuf, "%.7g", (double)s->opacity_threshold); /* the float as typed */
  double threshold = strtod(tbuf, NULL);
  const char *proj = s->camera.projection == RF_PROJECTION_PERSPECTIVE ? "perspective"
                                                                         : "parallel";
  char stripe[16] = "auto"; /* 0: the engine chooses */
  if (s->stripe > 0) snprintf(stripe, sizeof stripe, "%d", s->stripe);
  /* the light only when rf-view was started with one (a light given in a
   * request replaces the headlight, so the page sends it only then) */
  char light[64];
  snprintf(light, sizeof light, "%.17g,%.17g", s->light_azimuth, s->light_elevation);
  json_t *defaults =
      json_pack("{s:f, s:f, s:f, s:s, s:f, s:s, s:s, s:i, s:i, s:i, s:i, s:f, s:f, s:i, s:s, s:s}",
                "azimuth", s->camera.azimuth, "elevation", s->camera.elevation, "zoom",
                s->camera.zoom, "projection", proj, "fov", s->camera.fov, "size", size, "tf",
                o->tf_spec, "shading", s->shading, "shadows", s->shadows, "shadow-res",
                s->shadow_res > 0 ? s->shadow_res : RF_SHADOW_RES_DEFAULT, "shadow-level",
                s->shadow_level, "step", s->step,
                "opacity-threshold", threshold, "no-skip", !s->skip_empty, "traversal",
                rf_traversal_name(s->traversal), "stripe", stripe);
  if (defaults) json_object_set_new(defaults, "light", s->light ? json_string(light) : json_null());
  json_object_set_new(j, "defaults", defaults);
  if (o->have_range) {
    char range[64];
    snprintf(range, sizeof range, "%.17g,%.17g", o->range[0], o->range[1]);
    json_object_set_new(json_object_get(j, "defaults"), "range", json_string(range));
  }
  json_t *params = json_array(), *fixed = json_array(), *presets = json_array();
  for (size_t i = 0; view_param_render_name(i); i++)
    json_array_append_new(params, json_string(view_param_render_name(i)));
  for (size_t i = 0; view_param_fixed_name(i); i++)
    json_array_append_new(fixed, json_string(view_param_fixed_name(i)));
  for (size_t i = 0; i < rf_tf_preset_count(); i++)
    json_array_append_new(presets, json_pack("{s:s, s:s}", "name", rf_tf_preset_name(i),
                                             "description", rf_tf_preset_description(i)));
  json_object_set_new(j, "params", params);
  json_object_set_new(j, "fixed", fixed);
  json_object_set_new(j, "presets", presets);
  json_object_set_new(j, "command", json_string(sv->cfg.command));
  pthread_mutex_lock(&sv->lock);
  json_object_set_new(j, "served",
                      json_pack("{s:I, s:I, s:I, s:I, s:I, s:i}", "renders",
                                (json_int_t)sv->renders, "cancelled",
                                (json_int_t)sv->cancelled, "busy", (json_int_t)sv->busy,
                                "bad_requests", (json_int_t)sv->bad_requests, "refused",
                                (json_int_t)sv->refused, "renders_now", sv->njobs));
  pthread_mutex_unlock(&sv->lock);
  return reply_json(c, j);
}

/* ---- /render.png ---- */

typedef struct param_ctx {
  view_server *sv;
  rf_render_opts *o;
  int failed, n;
  const char *seen[MAX_PARAMS];
  const char *client;
  char err[ERRLEN];
} param_ctx;

static enum MHD_Result param_iter(void *cls, enum MHD_ValueKind kind, const char *key,
                                  size_t key_size, const char *value, size_t value_size) {
  param_ctx *p = cls;
  (void)kind;
  if (p->failed) return MHD_NO;
  p->failed = 1;
  if (!key || strlen(key) != key_size || key_size == 0) {
    snprintf(p->err, sizeof p->err, "a parameter with an empty or binary name");
    return MHD_NO;
  }
  if (key_size > 64) {
    snprintf(p->err, sizeof p->err, "unknown parameter '%.64s...'", key);
    return MHD_NO;
  }
  if (value && strlen(value) != value_size) {
    snprintf(p->err, sizeof p->err, "--%s: the value holds a NUL byte", key);
    return MHD_NO;
  }
  if (p->n == MAX_PARAMS) {
    snprintf(p->err, sizeof p->err, "more than %d parameters", MAX_PARAMS);
    return MHD_NO;
  }
  for (int i = 0; i < p->n; i++)
    if (strcmp(p->seen[i], key) == 0) {
      snprintf(p->err, sizeof p->err, "parameter '%s' given twice", key);
      return MHD_NO;
    }
  p->seen[p->n++] = key;
  if (!value) {
    snprintf(p->err, sizeof p->err, "--%s: missing value (%s=VALUE; flags =1 or =0)", key,
             key);
    return MHD_NO;
  }
  if (strcmp(key, "client") == 0) {
    size_t n = strlen(value);
    int ok = n >= 1 && n <= CLIENT_MAX;
    for (const char *q = value; ok && *q; q++)
      ok = (*q >= 'a' && *q <= 'z') || (*q >= 'A' && *q <= 'Z') || (*q >= '0' && *q <= '9') ||
           *q == '-' || *q == '_';
    if (!ok) {
      snprintf(p->err, sizeof p->err,
               "client: '%.80s' is not 1 to %d letters, digits, '-' or '_'", value,
               CLIENT_MAX);
      return MHD_NO;
    }
    p->client = value;
  }
  if (view_param_apply(p->o, &p->sv->cfg.limits, p->sv->diag, key, value, p->err,
                       sizeof p->err) != 0)
    return MHD_NO;
  p->failed = 0;
  return MHD_YES;
}

/* Enter the queue, cancelling this client's earlier renders; NULL when full. */
static job *job_enter(view_server *sv, const char *client) {
  job *j = calloc(1, sizeof *j);
  if (!j) return NULL;
  if (client) snprintf(j->client, sizeof j->client, "%s", client);
  pthread_mutex_lock(&sv->lock);
  /* A client's newer request replaces its older ones, so those do not count
   * against the bound (cancelled, they end soon); all together are held to
   * twice the bound. */
  int live = 0;
  for (job *q = sv->jobs; q; q = q->next) {
    if (client && strcmp(q->client, client) == 0)
      __atomic_store_n(&q->cancel, 1, __ATOMIC_RELAXED);
    live += !__atomic_load_n(&q->cancel, __ATOMIC_RELAXED);
  }
  if (sv->stopping || live >= sv->cfg.max_renders || sv->njobs >= 2 * sv->cfg.max_renders) {
    sv->busy++;
    pthread_mutex_unlock(&sv->lock);
    free(j);
    return NULL;
  }
  j->next = sv->jobs;
  sv->jobs = j;
  sv->njobs++;
  pthread_mutex_unlock(&sv->lock);
  return j;
}

static void job_leave(view_server *sv, job *j, rf_status st) {
  pthread_mutex_lock(&sv->lock);
  for (job **q = &sv->jobs; *q; q = &(*q)->next)
    if (*q == j) {
      *q = j->next;
      break;
    }
  sv->njobs--;
  if (st == RF_OK) sv->renders++;
  else if (st == RF_EABORT) sv->cancelled++;
  pthread_mutex_unlock(&sv->lock);
  free(j);
}

/* The frame's counters as the page shows them (one JSON line). */
static char *stats_line(view_server *sv, const rf_render_opts *o, const rf_worker_stats *pw,
                        int64_t held, double wall_s) {
  const rf_grid *g = rf_renderer_grid(sv->cfg.renderer);
  rf_worker_stats t;
  memset(&t, 0, sizeof t);
  for (int w = 0; w < o->workers; w++) rf_worker_stats_add(&t, &pw[w]);
  json_t *j = json_pack(
      "{s:f, s:f, s:i, s:i, s:i, s:I, s:I, s:I, s:I, s:I, s:I, s:I, s:I, s:s}", "ms",
      wall_s * 1e3, "render_ms", t.render_s * 1e3, "width", o->settings.width, "height",
      o->settings.height, "level", (int)o->hints.level, "fetches", (json_int_t)t.fetches, "decompressions",
      (json_int_t)t.decompressions, "bytes_read", (json_int_t)t.bytes_read, "cells_held",
      (json_int_t)held, "cells_total", (json_int_t)g->cells_total, "skipped_cells",
      (json_int_t)t.skipped_cells, "samples", (json_int_t)t.samples, "rays",
      (json_int_t)t.rays, "provider", rf_renderer_provider(sv->cfg.renderer));
  char *s = j ? json_dumps(j, JSON_COMPACT | JSON_PRESERVE_ORDER) : NULL;
  json_decref(j);
  return s;
}

static enum MHD_Result serve_render(view_server *sv, struct MHD_Connection *c) {
  double t0 = now_s();
  rf_render_opts o = *sv->cfg.base;
  param_ctx p;
  memset(&p, 0, sizeof p);
  p.sv = sv;
  p.o = &o;
  MHD_get_connection_values_n(c, MHD_GET_ARGUMENT_KIND, param_iter, &p);
  if (p.failed) {
    count(sv, &sv->bad_requests);
    return reply_text(c, MHD_HTTP_BAD_REQUEST, "%s", p.err);
  }
  view_params_finish(&o);

  double lo, hi;
  rf_tf *tf = NULL;
  rf_renderer_value_range(sv->cfg.renderer, &lo, &hi);
  if (rf_out_tf(&o, rf_renderer_grid(sv->cfg.renderer), lo, hi, &tf) != 0) {
    count(sv, &sv->bad_requests);
    return reply_text(c, MHD_HTTP_BAD_REQUEST, "--tf: '%s' does not fit the volume's values",
                      o.tf_spec);
  }
  o.settings.tf = tf;
  rf_image *img = NULL;
  rf_worker_stats *pw = calloc((size_t)o.workers, sizeof *pw);
  rf_status st = rf_image_create(&img, o.settings.width, o.settings.height, 1);
  if (st != RF_OK || !pw) {
    rf_tf_close(&tf);
    rf_image_close(&img);
    free(pw);
    return reply_text(c, MHD_HTTP_SERVICE_UNAVAILABLE, "out of memory for the image");
  }
  job *j = job_enter(sv, p.client);
  char err[ERRLEN] = "";
  int64_t held = 0; /* cells held after this render, read before the next can start */
  if (j) {
    o.settings.cancel = &j->cancel;
    pthread_mutex_lock(&sv->render_lock);
    st = __atomic_load_n(&j->cancel, __ATOMIC_RELAXED)
             ? RF_EABORT
             : rf_renderer_render(sv->cfg.renderer, &o.settings, img, pw, err, sizeof err);
    held = rf_renderer_cells_held(sv->cfg.renderer);
    pthread_mutex_unlock(&sv->render_lock);
    job_leave(sv, j, st);
  }
  rf_tf_close(&tf);
  enum MHD_Result res;
  if (!j) {
    res = reply_text(c, MHD_HTTP_SERVICE_UNAVAILABLE,
                     "busy: %d renders in progress or waiting (rf-view --max-renders)",
                     sv->cfg.max_renders);
  } else if (st == RF_OK) {
    unsigned char *png = NULL;
    size_t len = 0;
    char perr[ERRLEN];
    rf_status ps = rf_rgba_encode_png(rf_image_cframe(img, 0), o.settings.width,
                                      o.settings.height, &png, &len, perr, sizeof perr);
    char *stats = ps == RF_OK ? stats_line(sv, &o, pw, held, now_s() - t0) : NULL;
    if (ps != RF_OK) res = reply_text(c, MHD_HTTP_INTERNAL_SERVER_ERROR, "%s", perr);
    else if (!stats) res = reply_text(c, MHD_HTTP_INTERNAL_SERVER_ERROR, "out of memory");
    else res = reply(c, MHD_HTTP_OK, "image/png", png, len, 1, "X-RF-Stats", stats);
    if (ps == RF_OK && !stats) free(png);
    free(stats);
  } else if (st == RF_EABORT) {
    res = reply_text(c, MHD_HTTP_CONFLICT,
                     "render cancelled: a newer request from the same client replaced it");
  } else if (st == RF_EINVAL || st == RF_ERANGE) {
    count(sv, &sv->bad_requests);
    res = reply_text(c, MHD_HTTP_BAD_REQUEST, "%s", err[0] ? err : rf_strerror(st));
  } else {
    res = reply_text(c, MHD_HTTP_INTERNAL_SERVER_ERROR, "%s", err[0] ? err : rf_strerror(st));
  }
  rf_image_close(&img);
  free(pw);
  return res;
}

/* ---- dispatch ---- */

static enum MHD_Result handler(void *cls, struct MHD_Connection *c, const char *url,
                               const char *method, const char *version,
                               const char *upload_data, size_t *upload_data_size,
                               void **con_cls) {
  view_server *sv = cls;
  enum MHD_Result res;
  int from_query = 0;
  (void)version, (void)upload_data, (void)upload_data_size, (void)con_cls;
  if (!__atomic_load_n(&sv->ready, __ATOMIC_ACQUIRE)) /* before the line is printed */
    return reply_text(c, MHD_HTTP_SERVICE_UNAVAILABLE, "rf-view is starting");
  if (strcmp(method, MHD_HTTP_METHOD_GET) != 0)
    return reply_text(c, MHD_HTTP_METHOD_NOT_ALLOWED, "method %.32s: only GET is served",
                      method);
  if (refuse(sv, c, &from_query, &res)) return res;
  const char *te = MHD_lookup_connection_value(c, MHD_HEADER_KIND, "Transfer-Encoding");
  const char *cl = MHD_lookup_connection_value(c, MHD_HEADER_KIND, "Content-Length");
  if (te || (cl && strcmp(cl, "0") != 0)) {
    count(sv, &sv->bad_requests);
    return reply_text(c, MHD_HTTP_BAD_REQUEST, "a GET request has no body");
  }
  if (strcmp(url, "/render.png") == 0) return serve_render(sv, c);
  if (strcmp(url, "/info") == 0) return serve_info(sv, c);
  if (strcmp(url, "/favicon.ico") == 0) /* none: say so without an error */
    return reply(c, MHD_HTTP_NO_CONTENT, "text/plain", (void *)"", 0, 0, NULL, NULL);
  return serve_asset(sv, c, url, from_query);
}

static void mhd_log(void *cls, const char *fmt, va_list ap) {
  view_server *sv = cls;
  if (!sv->cfg.verbose) return;
  fprintf(stderr, "rf-view: libmicrohttpd: ");
  vfprintf(stderr, fmt, ap);
}

int view_server_start(view_server **out, const view_config *cfg, char *err, size_t errlen) {
  *out = NULL;
  view_server *sv = calloc(1, sizeof *sv);
  if (!sv || pthread_mutex_init(&sv->lock, NULL) != 0) {
    free(sv);
    snprintf(err, errlen, "out of memory");
    return -1;
  }
  if (pthread_mutex_init(&sv->render_lock, NULL) != 0) {
    pthread_mutex_destroy(&sv->lock);
    free(sv);
    snprintf(err, errlen, "out of memory");
    return -1;
  }
  sv->cfg = *cfg;
  unsigned char raw[TOKEN_BYTES];
  if (getrandom(raw, sizeof raw, 0) != (ssize_t)sizeof raw) {
    snprintf(err, errlen, "cannot draw a random token: %s", strerror(errno));
    view_server_stop(&sv);
    return -1;
  }
  for (int i = 0; i < TOKEN_BYTES; i++) snprintf(sv->token + 2 * i, 3, "%02x", raw[i]);
  const rf_grid *g = rf_renderer_grid(cfg->renderer);
  double d2 = 0;
  for (int a = 0; a < 3; a++) {
    double e = (double)g->dims[a] * g->spacing[a];
    d2 += e * e;
  }
  sv->diag = sqrt(d2);
  unsigned flags = MHD_USE_AUTO | MHD_USE_INTERNAL_POLLING_THREAD |
                   MHD_USE_THREAD_PER_CONNECTION | MHD_USE_ERROR_LOG;
  if (cfg->addr.ss_family == AF_INET6) flags |= MHD_USE_IPv6;
  sv->d = MHD_start_daemon(flags, 0, NULL, NULL, handler, sv, MHD_OPTION_SOCK_ADDR,
                           (const struct sockaddr *)&sv->cfg.addr, MHD_OPTION_CONNECTION_LIMIT,
                           (unsigned)cfg->max_connections, MHD_OPTION_PER_IP_CONNECTION_LIMIT,
                           (unsigned)0, MHD_OPTION_CONNECTION_TIMEOUT,
                           (unsigned)cfg->timeout_s, MHD_OPTION_CONNECTION_MEMORY_LIMIT,
                           (size_t)32768, MHD_OPTION_EXTERNAL_LOGGER, mhd_log, sv,
                           MHD_OPTION_END);
  if (!sv->d) {
    snprintf(err, errlen, "cannot listen: %s", errno ? strerror(errno) : "libmicrohttpd failed");
    view_server_stop(&sv);
    return -1;
  }
  const union MHD_DaemonInfo *info = MHD_get_daemon_info(sv->d, MHD_DAEMON_INFO_BIND_PORT);
  sv->port = info ? (int)info->port : 0;
  snprintf(sv->cookie_name, sizeof sv->cookie_name, "rf_view_token_%d", sv->port);
  __atomic_store_n(&sv->ready, 1, __ATOMIC_RELEASE);
  *out = sv;
  return 0;
}

int view_server_port(const view_server *s) { return s->port; }
const char *view_server_token(const view_server *s) { return s->token; }

void view_server_stop(view_server **sp) {
  if (!sp || !*sp) return;
  view_server *sv = *sp;
  pthread_mutex_lock(&sv->lock);
  sv->stopping = 1;
  for (job *q = sv->jobs; q; q = q->next) __atomic_store_n(&q->cancel, 1, __ATOMIC_RELAXED);
  pthread_mutex_unlock(&sv->lock);
  if (sv->d) MHD_stop_daemon(sv->d);
  pthread_mutex_destroy(&sv->lock);
  pthread_mutex_destroy(&sv->render_lock);
  free(sv);
  *sp = NULL;
}
