/* rf-view: look at a volume from a web page. The volume is opened once
 * through a lasting renderer (shm: in memory; disk: a brick store, out of
 * core) and an HTTP server (view_http.c) renders frames of it on request
 * for the page it serves (tools/rf-view/).
 *
 *   rf-view --volume=PATH [--provider=shm|disk] [start options: --level=N, ...]
 *           [render options: the page's defaults] [--listen=127.0.0.1:8080]
 *
 * It prints one line, "rf-view: serving http://HOST:PORT/?token=TOKEN", and
 * serves until SIGINT or SIGTERM. Exit codes: 0 after a signal, 1 an error
 * while starting (one line on stderr), 2 a bad command line.
 */
#include <arpa/inet.h>
#include <errno.h>
#include <malloc.h>
#include <netinet/in.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "args.h"
#include "levels.h"
#include "view_http.h"
#include "view_params.h"

#define ERRLEN 768
#define COMMAND_LEN 8192

typedef struct view_opts {
  rf_render_opts o;
  const char *listen;
  int max_size, max_renders, max_connections, timeout_s, verbose;
} view_opts;

static int fail(int rc, const char *fmt, const char *a, const char *b) {
  fprintf(stderr, "rf-view: ");
  fprintf(stderr, fmt, a, b);
  fputc('\n', stderr);
  return rc;
}

static void usage(FILE *out) {
  fprintf(out,
          "usage: rf-view --volume=PATH [--provider=shm|disk] [options]\n"
          "Serve a page that renders the volume: drag to turn it, wheel to zoom.\n\n"
          "  --listen=HOST:PORT        where to listen (127.0.0.1:8080; port 0 picks one)\n"
          "  --max-size=N              largest image side a request may ask for (1024)\n"
          "  --max-renders=N           renders in progress or waiting at once (4)\n"
          "  --max-connections=N       open connections at once (64)\n"
          "  --timeout=S               idle connection timeout in seconds (10)\n"
          "  --verbose                 libmicrohttpd's messages on stderr\n"
          "  --help, --version\n\n"
          "Fixed at start (rf-render's options): --volume, --provider, --dims, --dtype,\n"
          "--spacing, --cell, --cache, --workers, --seed, --io-threads, --level=N (a store's\n"
          "or OME-Zarr's resolution level), --channel, --time (OME-Zarr), --series (DICOM).\n"
          "The page's defaults (rf-render's options, requests may change them): --azimuth,\n"
          "--elevation, --zoom, --projection, --fov, --size, --tf, --range, --shading,\n"
          "--step, --opacity-threshold, --no-skip, --traversal, --stripe.\n"
          "See docs/viewer.md for the HTTP API.\n");
}

static int int_opt(const char *name, const char *v, int lo, int hi, int *out) {
  char *e;
  errno = 0;
  long x = strtol(v, &e, 10);
  if (!*v || *e || errno || x < lo || x > hi) {
    fprintf(stderr, "rf-view: --%s: '%s' is not an integer in [%d, %d]\n", name, v, lo, hi);
    return -1;
  }
  *out = (int)x;
  return 0;
}

/* rf-view's own options; 1 if name is not one of them. */
static int own_option(view_opts *v, const char *name, const char *val) {
  if (strcmp(name, "listen") == 0) return v->listen = val, 0;
  if (strcmp(name, "max-size") == 0) return int_opt(name, val, 1, 16384, &v->max_size);
  if (strcmp(name, "max-renders") == 0) return int_opt(name, val, 1, 1024, &v->max_renders);
  if (strcmp(name, "max-connections") == 0)
    return int_opt(name, val, 2, 4096, &v->max_connections);
  if (strcmp(name, "timeout") == 0) return int_opt(name, val, 1, 3600, &v->timeout_s);
  return 1;
}

static int takes_value(const char *name) {
  static const char *const own[] = {"listen", "max-size", "max-renders", "max-connections",
                                    "timeout"};
  for (size_t i = 0; i < sizeof own / sizeof own[0]; i++)
    if (strcmp(own[i], name) == 0) return 1;
  return rf_args_is_flag(name) == 0;
}

/* Returns -1 to go on, else the exit code. */
static int parse(view_opts *v, int argc, char **argv) {
  char err[ERRLEN], name[64];
  view_limits lim = {v->max_size, 1e300};
  for (int i = 1; i < argc; i++) {
    const char *a = argv[i];
    if (strcmp(a, "-h") == 0 || strcmp(a, "--help") == 0) return usage(stdout), 0;
    if (strcmp(a, "--version") == 0) return printf("rf-view %s\n", RF_VERSION_STRING), 0;
    if (strcmp(a, "--verbose") == 0) {
      v->verbose = 1;
      continue;
    }
    if (strncmp(a, "--", 2) != 0 || !a[2])
      return fail(2, "unexpected argument '%s' (see rf-view --help)", a, "");
    const char *eq = strchr(a + 2, '=');
    size_t n = eq ? (size_t)(eq - a - 2) : strlen(a + 2);
    if (n >= sizeof name) return fail(2, "unknown option '%s' (see rf-view --help)", a, "");
    memcpy(name, a + 2, n);
    name[n] = '\0';
    const char *val = eq ? eq + 1 : NULL;
    if (!val && takes_value(name) && i + 1 < argc && strncmp(argv[i + 1], "--", 2) != 0)
      val = argv[++i];
    if (takes_value(name) && rf_args_is_flag(name) == -1) { /* rf-view's own */
      if (!val) return fail(2, "--%s: missing value", name, "");
      if (own_option(v, name, val) != 0) return 2;
      continue;
    }
    view_param_kind k = view_param_classify(name);
    if (k == VIEW_PARAM_FIXED) {
      if (rf_args_set(&v->o, name, val, err, sizeof err) != 0) return fail(2, "%s", err, "");
    } else if (k == VIEW_PARAM_RENDER) {
      const char *fv = val;
      if (rf_args_is_flag(name) == 1) {
        if (val) return fail(2, "--%s: '%s' given, but the option takes no value", name, val);
        fv = "1";
      } else if (!val) {
        return fail(2, "--%s: missing value", name, "");
      }
      lim.max_size = v->max_size;
      if (view_param_apply(&v->o, &lim, 0, name, fv, err, sizeof err) != 0)
        return fail(2, "%s", err, "");
    } else {
      return fail(2, "--%s: not an rf-view option (see rf-view --help)", name, "");
    }
  }
  if (!v->o.volume) return fail(2, "--volume=PATH is required (see rf-view --help)", "", "");
  if (v->o.level_auto)
    return fail(2, "--level=auto: rf-view opens one level for every view and zoom; give "
                "--level=N (rf-render --level=auto picks one per render)", "", "");
  if (v->o.settings.width > v->max_size || v->o.settings.height > v->max_size)
    return fail(2, "--size: larger than --max-size", "", "");
  return -1;
}

/* HOST:PORT, HOST an IPv4 literal, [IPv6] or localhost. */
static int parse_listen(const char *s, struct sockaddr_storage *ss, socklen_t *len,
                        int *loopback) {
  char host[64];
  const char *colon = s[0] == '[' ? strstr(s, "]:") : strrchr(s, ':');
  if (!colon) return -1;
  if (s[0] == '[') colon++;
  size_t n = (size_t)(colon - s);
  if (n == 0 || n >= sizeof host) return -1;
  memcpy(host, s, n);
  host[n] = '\0';
  char *e;
  errno = 0;
  long port = strtol(colon + 1, &e, 10);
  if (!colon[1] || *e || errno || port < 0 || port > 65535) return -1;
  memset(ss, 0, sizeof *ss);
  if (host[0] == '[') {
    struct sockaddr_in6 *a = (struct sockaddr_in6 *)ss;
    host[n - 1] = '\0';
    if (inet_pton(AF_INET6, host + 1, &a->sin6_addr) != 1) return -1;
    a->sin6_family = AF_INET6;
    a->sin6_port = htons((uint16_t)port);
    *len = sizeof *a;
    *loopback = IN6_IS_ADDR_LOOPBACK(&a->sin6_addr);
    return 0;
  }
  struct sockaddr_in *a = (struct sockaddr_in *)ss;
  if (strcmp(host, "localhost") == 0) strcpy(host, "127.0.0.1");
  if (inet_pton(AF_INET, host, &a->sin_addr) != 1) return -1;
  a->sin_family = AF_INET;
  a->sin_port = htons((uint16_t)port);
  *len = sizeof *a;
  *loopback = (ntohl(a->sin_addr.s_addr) >> 24) == 127;
  return 0;
}

/* rf-render's options that reproduce the start: the page appends the view. */
static int start_command(const view_opts *v, const rf_renderer *r, char *buf, size_t cap) {
  const rf_render_opts *o = &v->o;
  char piece[600];
  static const char *const dtypes[] = {"uint8", "uint16", "int16", "float32"};
  snprintf(buf, cap, "rf-render");
  int bad = 0;
#define ADD(...)                                              \
  do {                                                        \
    snprintf(piece, sizeof piece, __VA_ARGS__);               \
    bad |= (strlen(buf) + 2 > cap);                           \
    if (!bad) strcat(buf, " ");                               \
    bad |= bad || view_shell_append(buf, cap, piece) != 0;    \
  } while (0)
  ADD("--provider=%s", rf_renderer_provider(r));
  ADD("--volume=%s", o->volume);
  if (o->hints.have_dims)
    ADD("--dims=%lld,%lld,%lld", (long long)o->hints.dims[0], (long long)o->hints.dims[1],
        (long long)o->hints.dims[2]);
  if (o->hints.have_dtype && (unsigned)o->hints.dtype < 4) ADD("--dtype=%s", dtypes[o->hints.dtype]);
  if (o->hints.have_spacing)
    ADD("--spacing=%.17g,%.17g,%.17g", o->hints.spacing[0], o->hints.spacing[1],
        o->hints.spacing[2]);
  if (o->hints.level > 0) ADD("--level=%d", (int)o->hints.level);
  if (o->hints.channel > 0) ADD("--channel=%d", (int)o->hints.channel);
  if (o->hints.time > 0) ADD("--time=%d", (int)o->hints.time);
  if (o->hints.series) ADD("--series=%s", o->hints.series);
  ADD("--cell=%d", rf_renderer_grid(r)->cell);
  ADD("--cache=%d", o->cache);
  ADD("--workers=%d", o->workers);
  ADD("--seed=%llu", (unsigned long long)o->settings.seed);
  if (strcmp(rf_renderer_provider(r), "disk") == 0) ADD("--io-threads=%d", o->io_threads);
#undef ADD
  return bad ? -1 : 0;
}

int main(int argc, char **argv) {
  /* A server makes every frame's arrays afresh, on many threads. glibc's
   * mmap threshold rises to the largest block freed, after which such
   * arrays come from the threads' arenas and their pages stay; a fixed
   * threshold keeps every large block mapped and given back when freed, so
   * the server's memory does not creep with its renders. */
  mallopt(M_MMAP_THRESHOLD, 128 * 1024);
  rf_render_settings engine;
  view_opts v;
  memset(&v, 0, sizeof v);
  rf_render_settings_default(&engine);
  rf_args_defaults(&v.o, &engine);
  v.listen = "127.0.0.1:8080";
  v.max_size = 1024;
  v.max_renders = 4;
  v.max_connections = 64;
  v.timeout_s = 10;
  int rc = parse(&v, argc, argv);
  if (rc >= 0) return rc;
  view_params_finish(&v.o);
  if (rf_tool_resolve_level_as(&v.o, "rf-view") != 0) return 1; /* --level=N the input has */

  view_config cfg;
  memset(&cfg, 0, sizeof cfg);
  int loopback = 0;
  if (parse_listen(v.listen, &cfg.addr, &cfg.addr_len, &loopback) != 0)
    return fail(2, "--listen: '%s' is not HOST:PORT (an IPv4 address, [IPv6] or localhost; "
                "port 0..65535)", v.listen, "");

  /* Signals go to sigwait below; the server's threads inherit the mask. */
  sigset_t sigs;
  sigemptyset(&sigs);
  sigaddset(&sigs, SIGINT);
  sigaddset(&sigs, SIGTERM);
  pthread_sigmask(SIG_BLOCK, &sigs, NULL);
  signal(SIGPIPE, SIG_IGN);

  char err[ERRLEN] = "";
  rf_renderer_settings rs;
  rf_renderer_settings_default(&rs);
  rs.provider = v.o.provider;
  rs.volume = v.o.volume;
  rs.hints = v.o.hints;
  rs.cell = v.o.cell;
  rs.cell_given = v.o.cell_given;
  rs.workers = v.o.workers;
  rs.seed = v.o.settings.seed;
  rs.io_threads = v.o.io_threads;
  rf_renderer *r = NULL;
  if (rf_renderer_open(&r, &rs, err, sizeof err) != RF_OK) return fail(1, "%s", err, "");
  /* Without --step, the page's default follows the level opened, as rf-render's does. */
  rf_tool_default_step(&v.o, rf_renderer_grid(r));
  rf_tool_shadow_levels(&v.o, rf_renderer_grid(r));

  static char command[COMMAND_LEN];
  if (start_command(&v, r, command, sizeof command) != 0) {
    rf_renderer_close(&r);
    return fail(1, "the volume's path is too long", "", "");
  }
  cfg.base = &v.o;
  cfg.renderer = r;
  cfg.limits.max_size = v.max_size;
  cfg.limits.max_samples = 65536;
  cfg.max_renders = v.max_renders;
  cfg.max_connections = v.max_connections;
  cfg.timeout_s = v.timeout_s;
  cfg.command = command;
  cfg.verbose = v.verbose;
  view_server *sv = NULL;
  if (view_server_start(&sv, &cfg, err, sizeof err) != 0) {
    rf_renderer_close(&r);
    return fail(1, "--listen=%s: %s", v.listen, err);
  }
  char host[64];
  size_t hn = (size_t)(strrchr(v.listen, ':') - v.listen);
  snprintf(host, sizeof host, "%.*s", (int)hn, v.listen);
  if (!loopback)
    fprintf(stderr, "rf-view: listening on %s:%d, which is not a loopback address: other "
            "machines can reach it (the token is still required)\n", host,
            view_server_port(sv));
  printf("rf-view: serving http://%s:%d/?token=%s\n", host, view_server_port(sv),
         view_server_token(sv));
  fflush(stdout);

  int sig = 0;
  sigwait(&sigs, &sig);
  view_server_stop(&sv);
  rf_renderer_close(&r);
  return 0;
}
