/* rf-gen: write one of the paper's synthetic data sets (rf_dataset_*) as a
 * volume file. Options come from one small table; every failure is one line
 * on stderr. Exit status as rf-render's: 0 done, 1 a failure while working,
 * 2 a bad command line. Output: NRRD (via rf_volume_write_nrrd), or a brick
 * store (.rfb, via rf_store_write_dataset: streamed slab by slab, the whole
 * volume is never held, so 2048^3 fits in little memory). */
#include <stdio.h>
#include <string.h>

#include "rayfront/store.h"
#include "rayfront/rayfront.h"
#include "paths.h"

#define MAX_SIZE 4096

typedef struct gen_args {
  const char *dataset;
  int64_t dims[3];
  const char *out;
  int help;
  int cell;   /* .rfb: cell edge */
  int levels; /* .rfb: resolution levels, level 0 included (1), or RF_STORE_LEVELS_AUTO */
  int levels_given; /* --levels needs a .rfb output */
  int cell_given;   /* so does --cell */
} gen_args;

typedef int (*opt_fn)(gen_args *a, const char *val);

static int fail(const char *msg, const char *what) {
  char line[1024];
  snprintf(line, sizeof line, "%s%s%s", msg, what ? " " : "", what ? what : "");
  rf_tool_print(stderr, "rf-gen", line);
  return -1;
}

/* One size: a decimal integer in [1, MAX_SIZE]. */
static int parse_dim(const char *s, size_t n, int64_t *out) {
  int64_t v = 0;
  if (n == 0) return -1;
  for (size_t i = 0; i < n; i++) {
    if (s[i] < '0' || s[i] > '9') return -1;
    v = v * 10 + (s[i] - '0');
    if (v > MAX_SIZE) return -1;
  }
  if (v < 1) return -1;
  *out = v;
  return 0;
}

/* "N" (a cube) or "X,Y,Z". */
static int opt_size(gen_args *a, const char *val) {
  const char *c1 = strchr(val, ','), *c2 = c1 ? strchr(c1 + 1, ',') : NULL;
  int bad;
  if (!c1) {
    bad = parse_dim(val, strlen(val), &a->dims[0]);
    a->dims[1] = a->dims[2] = a->dims[0];
  } else {
    bad = !c2 || strchr(c2 + 1, ',') || parse_dim(val, (size_t)(c1 - val), &a->dims[0]) ||
          parse_dim(c1 + 1, (size_t)(c2 - c1 - 1), &a->dims[1]) ||
          parse_dim(c2 + 1, strlen(c2 + 1), &a->dims[2]);
  }
  if (!bad) return 0;
  fprintf(stderr, "rf-gen: bad size '%s': want N or X,Y,Z, each an integer from 1 to %d\n", val,
          MAX_SIZE);
  return -1;
}

static int opt_output(gen_args *a, const char *val) {
  if (!*val) return fail("empty output name", NULL);
  a->out = val;
  return 0;
}

static int opt_cell(gen_args *a, const char *val) {
  int64_t v;
  if (parse_dim(val, strlen(val), &v) == 0 && v >= 2 && v <= 1024)
    return a->cell = (int)v, a->cell_given = 1, 0;
  return fail("bad --cell (want an integer from 2 to 1024):", val);
}

/* auto (down to one cell) or 1..RF_STORE_MAX_LEVELS, as rf-brick build's. */
static int opt_levels(gen_args *a, const char *val) {
  int64_t v;
  a->levels_given = 1;
  if (strcmp(val, "auto") == 0) return a->levels = RF_STORE_LEVELS_AUTO, 0;
  if (parse_dim(val, strlen(val), &v) == 0 && v <= RF_STORE_MAX_LEVELS) return a->levels = (int)v, 0;
  return fail("bad --levels (want auto or 1..32, level 0 included):", val);
}

static int opt_help(gen_args *a, const char *val) {
  (void)val;
  a->help = 1;
  return 0;
}

static const struct option {
  const char *name; /* --name */
  char letter;      /* -l, or 0 */
  int has_value;
  opt_fn fn;
  const char *help;
} options[] = {
    {"size", 's', 1, opt_size, "N or X,Y,Z voxels, each 1..4096 (default 128)"},
    {"output", 'o', 1, opt_output, "output file (.nrrd, or .rfb: a brick store)"},
    {"cell", 'c', 1, opt_cell, ".rfb: cell edge in voxels (default 16)"},
    {"levels", 'l', 1, opt_levels, ".rfb: resolution levels, auto or 1..32 (default 1)"},
    {"help", 'h', 0, opt_help, "show this help"},
    {"version", 'V', 0, opt_help, "print the version"},
};
#define N_OPTIONS (sizeof options / sizeof options[0])

static void usage(FILE *f) {
  fprintf(f,
          "usage: rf-gen NAME [--size=N|X,Y,Z] -o OUT.nrrd\n"
          "       rf-gen NAME [--size=N|X,Y,Z] [--cell=C] [--levels=auto|N] -o OUT.rfb\n"
          "Write one of the paper's synthetic data sets as an NRRD volume or a brick store.\n"
          "  NAME: transparent (all clear), head (MRI/CT-like phantom) or spheres (252\n"
          "        spheres on a geodesic icosahedron); uint8 voxels, spacing 1\n");
  for (size_t i = 0; i < N_OPTIONS; i++)
    fprintf(f, "  -%c, --%-8s %s\n", options[i].letter, options[i].name, options[i].help);
  fprintf(f, "Options take --opt=value, --opt value or -l value. Render the result with\n"
             "rf-render --volume=OUT --tf=NAME (the preset of the same name).\n"
             "Exit status: 0 done, 1 an error while writing (one line on stderr, no\n"
             "partial file), 2 a bad command line.\n");
}

/* The option argv[*i] names ("--name", "--name=v", "-l", "-l v"); its value
 * may be the next argument, in which case *i advances. */
static int parse_option(gen_args *a, int argc, char **argv, int *i) {
  const char *arg = argv[*i], *val = NULL;
  const struct option *o = NULL;
  for (size_t k = 0; k < N_OPTIONS && !o; k++) {
    size_t n = strlen(options[k].name);
    if (arg[1] == '-' && strncmp(arg + 2, options[k].name, n) == 0 &&
        (arg[2 + n] == '\0' || arg[2 + n] == '='))
      o = &options[k], val = arg[2 + n] == '=' ? arg + 3 + n : NULL;
    else if (arg[1] == options[k].letter && arg[2] == '\0')
      o = &options[k];
  }
  if (!o) return fail("unknown option", arg);
  if (o->has_value && !val) {
    if (*i + 1 >= argc) return fail("missing value for", arg);
    val = argv[++*i];
  } else if (!o->has_value && val) {
    return fail("option takes no value:", arg);
  }
  return o->fn(a, val);
}

static int parse_args(gen_args *a, int argc, char **argv) {
  for (int i = 1; i < argc; i++) {
    if (argv[i][0] == '-' && argv[i][1] != '\0') {
      if (parse_option(a, argc, argv, &i) != 0) return -1;
    } else if (!a->dataset) {
      a->dataset = argv[i];
    } else {
      return fail("unexpected argument", argv[i]);
    }
  }
  return 0;
}

static int ends_with(const char *s, const char *suffix) {
  size_t n = strlen(s), m = strlen(suffix);
  return n >= m && strcmp(s + n - m, suffix) == 0;
}

static int generate(const gen_args *a, rf_dataset d) {
  rf_volume *v = NULL;
  char err[512];
  rf_status s = rf_dataset_volume(d, a->dims, &v);
  if (s != RF_OK) {
    fprintf(stderr, "rf-gen: cannot generate %s: %s\n", a->dataset, rf_strerror(s));
    return 1;
  }
  s = rf_volume_write_nrrd(v, a->out, err, sizeof err);
  rf_volume_close(&v);
  if (s != RF_OK) {
    rf_tool_print(stderr, "rf-gen", err);
    return 1;
  }
  return 0;
}

/* Straight into a brick store, a few planes at a time. */
static int generate_store(const gen_args *a, rf_dataset d) {
  rf_store_writer_settings ws;
  char err[512];
  rf_store_writer_settings_default(&ws);
  ws.cell = a->cell;
  ws.levels = a->levels;
  if (rf_store_write_dataset(a->out, d, a->dims, &ws, err, sizeof err) == RF_OK) return 0;
  rf_tool_print(stderr, "rf-gen", err);
  return 1;
}

int main(int argc, char **argv) {
  gen_args a = {NULL, {128, 128, 128}, NULL, 0, 16, 1, 0, 0};
  rf_dataset d;
  for (int i = 1; i < argc; i++)
    if (strcmp(argv[i], "--version") == 0 || strcmp(argv[i], "-V") == 0)
      return printf("rf-gen %s\n", RF_VERSION_STRING), 0;
  if (parse_args(&a, argc, argv) != 0) return 2;
  if (a.help) {
    usage(stdout);
    return 0;
  }
  if (!a.dataset) return fail("missing data set NAME (try --help)", NULL), 2;
  if (rf_dataset_parse(a.dataset, &d) != RF_OK) {
    fprintf(stderr, "rf-gen: unknown data set '%s' (want transparent, head or spheres)\n",
            a.dataset);
    return 2;
  }
  if (!a.out) return fail("missing -o OUT", NULL), 2;
  if (a.levels_given && !ends_with(a.out, ".rfb"))
    return fail("--levels is for a brick store (-o OUT.rfb), not", a.out), 2;
  if (a.cell_given && !ends_with(a.out, ".rfb"))
    return fail("--cell is for a brick store (-o OUT.rfb), not", a.out), 2;
  rf_tool_cleanup_on_signals(NULL); /* Ctrl-C leaves no temporary */
  char err[1024];
  if (rf_output_check(a.out, err, sizeof err) != RF_OK) { /* before the volume is made */
    rf_tool_print(stderr, "rf-gen", err);
    return 1;
  }
  if (ends_with(a.out, ".rfb")) return generate_store(&a, d);
  return generate(&a, d);
}
