/* The tools' file helpers (paths.h). */
#include "paths.h"

#include <signal.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include "rayfront/output.h"

void rf_tool_print(FILE *f, const char *prog, const char *line) {
  char out[4096];
  size_t n = 0;
  for (const unsigned char *p = (const unsigned char *)line; *p && n + 5 < sizeof out; p++) {
    if (*p >= 0x20 && *p != 0x7f) {
      out[n++] = (char)*p;
      continue;
    }
    out[n++] = '\\';
    if (*p == '\n') out[n++] = 'n';
    else if (*p == '\t') out[n++] = 't';
    else if (*p == '\r') out[n++] = 'r';
    else n += (size_t)snprintf(out + n, sizeof out - n, "x%02x", *p);
  }
  out[n] = '\0';
  fprintf(f, "%s: %s\n", prog, out);
  fflush(f);
}

void rf_tool_path_id(const char *path, rf_tool_id *id) {
  struct stat st;
  memset(id, 0, sizeof *id);
  if (stat(path, &st) == 0) {
    /* A device or FIFO is written in place, destroying nothing: two outputs
     * may share one (/dev/stdout), and it is no input to protect. */
    id->dev = st.st_dev, id->ino = st.st_ino, id->known = S_ISREG(st.st_mode) || S_ISDIR(st.st_mode);
    return;
  }
  const char *slash = strrchr(path, '/');
  char dir[4096];
  size_t n = slash ? (size_t)(slash - path) : 1;
  if (slash && n == 0) n = 1;
  if (n >= sizeof dir) return;
  memcpy(dir, slash ? path : ".", n);
  dir[n] = '\0';
  if (stat(dir, &st) != 0) return;
  const char *base = slash ? slash + 1 : path;
  if (strlen(base) >= sizeof id->name) return; /* longer than any legal name */
  id->dev = st.st_dev, id->ino = st.st_ino, id->known = 1;
  id->named = 1;
  strcpy(id->name, base);
}

int rf_tool_same_id(const rf_tool_id *a, const rf_tool_id *b) {
  if (!a->known || !b->known || a->dev != b->dev || a->ino != b->ino) return 0;
  if (!a->named || !b->named) return !a->named && !b->named;
  return strcmp(a->name, b->name) == 0;
}

int rf_tool_same_file(const char *a, const char *b) {
  rf_tool_id x, y;
  rf_tool_path_id(a, &x);
  rf_tool_path_id(b, &y);
  return rf_tool_same_id(&x, &y);
}

static void (*cleanup_extra)(void);

static void on_fatal_signal(int sig) {
  rf_output_remove_temporaries();
  if (cleanup_extra) cleanup_extra();
  signal(sig, SIG_DFL);
  raise(sig);
}

void rf_tool_cleanup_on_signals(void (*extra)(void)) {
  static const int sigs[] = {SIGINT, SIGTERM, SIGHUP, SIGPIPE};
  cleanup_extra = extra;
  for (size_t i = 0; i < sizeof sigs / sizeof sigs[0]; i++) {
    struct sigaction sa, old;
    memset(&sa, 0, sizeof sa);
    sa.sa_handler = on_fatal_signal;
    sigemptyset(&sa.sa_mask);
    /* A signal ignored by whoever started us (nohup, a shell's &) stays so. */
    if (sigaction(sigs[i], NULL, &old) == 0 && old.sa_handler == SIG_IGN) continue;
    sigaction(sigs[i], &sa, NULL);
  }
}
