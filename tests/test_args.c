/* rf-render's option parser (tools/args.c, compiled into this test): the
 * defaults, every option in both spellings, and every bad command line giving
 * exit code 2 and exactly its one error line. */
#include <math.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include <cmocka.h>

#include "../tools/args.h"

typedef struct result {
  int rc;
  char out[8192];
  char err[1024];
} result;

/* The engine's defaults stand-in: fields the tool must leave alone carry
 * recognisable values. */
static void engine_defaults(rf_render_settings *s) {
  memset(s, 0, sizeof *s);
  s->skip_empty = 1;
  s->opacity_threshold = 0.99f;
  s->ray_budget_bytes = 12345;
}

static void slurp(FILE *f, char *buf, size_t n) {
  fflush(f);
  rewind(f);
  size_t got = fread(buf, 1, n - 1, f);
  buf[got] = '\0';
  fclose(f);
}

/* Parse "rf-render " + line, split at spaces. */
static void parse(const char *line, rf_render_opts *o, result *r) {
  static char store[4096];
  char *argv[128];
  int argc = 0;
  rf_render_settings eng;
  engine_defaults(&eng);
  rf_args_defaults(o, &eng);
  snprintf(store, sizeof store, "%s", line);
  argv[argc++] = "rf-render";
  for (char *t = strtok(store, " "); t && argc < 127; t = strtok(NULL, " ")) argv[argc++] = t;
  argv[argc] = NULL;
  FILE *out = tmpfile(), *err = tmpfile();
  assert_non_null(out);
  assert_non_null(err);
  r->rc = rf_args_parse(o, argc, argv, out, err);
  slurp(out, r->out, sizeof r->out);
  slurp(err, r->err, sizeof r->err);
}

static void test_defaults(void **state) {
  (void)state;
  rf_render_opts o;
  result r;
  parse("--volume=v.nrrd", &o, &r);
  assert_int_equal(r.rc, RF_ARGS_RUN);
  assert_string_equal(r.err, "");
  assert_string_equal(r.out, "");
  long cores = sysconf(_SC_NPROCESSORS_ONLN);
  const rf_render_settings *s = &o.settings;
  assert_string_equal(o.provider, "shm");
  assert_string_equal(o.volume, "v.nrrd");
  assert_int_equal(o.hints.have_dims + o.hints.have_dtype + o.hints.have_spacing, 0);
  assert_int_equal(o.cell, 32); /* RF_DEFAULT_CELL, the documented default */
  assert_int_equal(o.cache, 64);
  assert_int_equal(s->cache_cells, 64);
  assert_int_equal(o.workers, cores < 1 ? 1 : cores);
  assert_int_equal(s->workers, o.workers);
  assert_int_equal(s->stripe, 0); /* auto */
  assert_int_equal(s->seed, 1);
  assert_int_equal(s->traversal, RF_TRAVERSAL_RAYFRONT);
  assert_int_equal(s->camera.projection, RF_PROJECTION_PARALLEL);
  assert_true(s->camera.azimuth == 30 && s->camera.elevation == 20);
  assert_true(s->camera.zoom == 1 && s->camera.fov == 30);
  assert_int_equal(s->frames, 1);
  assert_true(s->rotate == 1);
  assert_int_equal(o.frames_per_phase_auto, 1);
  assert_int_equal(s->frames_per_phase, 0);
  assert_int_equal(s->width, 256);
  assert_int_equal(s->height, 256);
  assert_true(s->step == 0.5);
  assert_string_equal(o.tf_spec, "ramp:0.1,0.9,1");
  assert_int_equal(o.have_range, 0);
  assert_int_equal(s->shading, 0);
  assert_string_equal(o.output, "frame.png");
  assert_null(o.stats);
  assert_null(o.wave);
  assert_int_equal(o.quiet, 0);
  assert_int_equal(o.no_output, 0);
  assert_int_equal(o.drop_cache, 0);
  parse("--volume=v.nrrd --frames=3 --no-output", &o, &r); /* no frames, so no pattern */
  assert_int_equal(r.rc, RF_ARGS_RUN);
  assert_int_equal(o.no_output, 1);
  assert_null(o.output);
  parse("--volume=v.nrrd", &o, &r);
  assert_int_equal(o.io_threads, 2);
  assert_true(o.latency_ms == 0 && o.bandwidth_mbs == 0);
  /* Engine defaults survive. */
  assert_int_equal(s->skip_empty, 1);
  assert_true(s->opacity_threshold == 0.99f);
  assert_int_equal(s->ray_budget_bytes, 12345);
  assert_null(s->tf);

  parse("--volume=v.nrrd --frames=30", &o, &r);
  assert_int_equal(r.rc, RF_ARGS_RUN);
  assert_string_equal(o.output, "frame-%03d.png");
}

static void check_all(const rf_render_opts *o) {
  const rf_render_settings *s = &o->settings;
  assert_string_equal(o->volume, "v.raw");
  assert_string_equal(o->provider, "disk");
  assert_true(o->hints.have_dims && o->hints.dims[0] == 10 && o->hints.dims[1] == 20 &&
              o->hints.dims[2] == 30);
  assert_true(o->hints.have_dtype && o->hints.dtype == RF_DTYPE_INT16);
  assert_true(o->hints.have_spacing && o->hints.spacing[0] == 0.5 &&
              o->hints.spacing[1] == 1 && o->hints.spacing[2] == 2e-3);
  assert_int_equal(o->cell, 8);
  assert_int_equal(o->cache, 1);
  assert_int_equal(s->cache_cells, 1);
  assert_int_equal(o->workers, 3);
  assert_int_equal(s->workers, 3);
  assert_int_equal(s->stripe, 2);
  assert_true(s->seed == UINT64_MAX);
  assert_int_equal(s->traversal, RF_TRAVERSAL_HILBERT);
  assert_int_equal(s->camera.projection, RF_PROJECTION_PERSPECTIVE);
  assert_true(s->camera.azimuth == -45.5);
  assert_true(s->camera.elevation == 89.9);
  assert_true(s->camera.zoom == 2.5);
  assert_true(s->camera.fov == 60);
  assert_int_equal(s->frames, 30);
  assert_true(s->rotate == -1);
  assert_int_equal(o->frames_per_phase_auto, 0);
  assert_int_equal(s->frames_per_phase, 7);
  assert_int_equal(s->width, 640);
  assert_int_equal(s->height, 480);
  assert_true(s->step == 0.25);
  assert_string_equal(o->tf_spec, "head");
  assert_true(o->have_range && o->range[0] == -10 && o->range[1] == 300);
  assert_int_equal(s->shading, 1);
  assert_int_equal(s->skip_empty, 0);
  assert_true(s->opacity_threshold == 0.95f);
  assert_string_equal(o->output, "o-%04d.png");
  assert_string_equal(o->stats, "s.json");
  assert_null(o->wave); /* --wave needs the ray-front; test_good has it */
  assert_true(o->memory == 1610612736u);
  assert_int_equal(o->quiet, 1);
  assert_int_equal(o->progress, 0);
  assert_int_equal(o->drop_cache, 1);
  assert_int_equal(o->io_threads, 4);
  assert_true(o->latency_ms == 1.5);
  assert_true(o->bandwidth_mbs == 100);
}

static const char *const all_eq =
    "--volume=v.raw --provider=disk --dims=10,20,30 --dtype=int16 --spacing=0.5,1,2e-3 "
    "--cell=8 --cache=1 --workers=3 --stripe=2 --seed=18446744073709551615 "
    "--traversal=hilbert --projection=perspective --azimuth=-45.5 --elevation=89.9 --zoom=2.5 "
    "--fov=60 --frames=30 --rotate=-1 --frames-per-phase=7 --size=640x480 --step=0.25 "
    "--tf=head --range=-10,300 --shading --output=o-%04d.png --stats=s.json --quiet --no-skip "
    "--opacity-threshold=0.95 --memory=1.5G --drop-cache --io-threads=4 --latency=1.5 "
    "--bandwidth=100";

static void test_all_options(void **state) {
  (void)state;
  rf_render_opts o;
  result r;
  parse(all_eq, &o, &r);
  if (r.rc != RF_ARGS_RUN) fail_msg("%s", r.err);
  check_all(&o);
  /* The same with "--opt value": every '=' after an option name becomes a space. */
  char spaced[4096];
  snprintf(spaced, sizeof spaced, "%s", all_eq);
  for (char *p = spaced; (p = strstr(p, "--")); p += 2) {
    char *eq = strchr(p, '='), *sp = strchr(p, ' ');
    if (eq && (!sp || eq < sp)) *eq = ' ';
  }
  parse(spaced, &o, &r);
  if (r.rc != RF_ARGS_RUN) fail_msg("%s", r.err);
  check_all(&o);
}

static void test_spellings(void **state) {
  (void)state;
  rf_render_opts o;
  result r;
  parse("--volume=v --cell=8 --cell=32 --frames-per-phase=3 --frames-per-phase=auto --size=100",
        &o, &r);
  assert_int_equal(r.rc, RF_ARGS_RUN);
  assert_int_equal(o.cell, 32);
  assert_int_equal(o.frames_per_phase_auto, 1);
  assert_int_equal(o.settings.frames_per_phase, 0);
  assert_int_equal(o.settings.width, 100);
  assert_int_equal(o.settings.height, 100);
  /* Negative numbers may follow as separate values. */
  parse("--volume v --azimuth -30 --elevation -89.5 --range -1e3,-5 --rotate +2", &o, &r);
  assert_int_equal(r.rc, RF_ARGS_RUN);
  assert_true(o.settings.camera.azimuth == -30 && o.settings.camera.elevation == -89.5);
  assert_true(o.range[0] == -1000 && o.range[1] == -5 && o.settings.rotate == 2);
  const char *ok_patterns[] = {"--frames=1 --output=plain.png", "--frames=1 --output=f-%d.png",
                               "--frames=2 --output=f-%i.png", "--frames=2 --output=f%-5d.png",
                               "--frames=2 --output=100%%-%03d.png", "--frames=2 --output=%.4d",
                               "--frames=2 --output=%+05d.png", "--wave=w%d.png"};
  for (size_t i = 0; i < sizeof ok_patterns / sizeof ok_patterns[0]; i++) {
    char line[256];
    snprintf(line, sizeof line, "--volume=v %s", ok_patterns[i]);
    parse(line, &o, &r);
    if (r.rc != RF_ARGS_RUN) fail_msg("%s: %s", line, r.err);
  }
  /* Sizes: bytes, K, M, G, T in powers of 1024, an optional B or iB. */
  static const struct {
    const char *arg;
    uint64_t bytes;
  } sizes[] = {{"--memory=512M", 536870912u}, {"--memory=4G", 4294967296u},
               {"--memory=1048576", 1048576u}, {"--memory=2gib", 2147483648u},
               {"--memory=1T", 1099511627776u}, {"--memory=64MB", 67108864u}};
  for (size_t i = 0; i < sizeof sizes / sizeof sizes[0]; i++) {
    char line[256];
    snprintf(line, sizeof line, "--volume=v %s", sizes[i].arg);
    parse(line, &o, &r);
    if (r.rc != RF_ARGS_RUN) fail_msg("%s: %s", line, r.err);
    assert_true(o.memory == sizes[i].bytes);
  }
  parse("--volume=v --opacity-threshold=1e-30", &o, &r);
  assert_int_equal(r.rc, RF_ARGS_RUN);
  assert_true(o.settings.opacity_threshold > 0.0f);
  parse("--volume=v --dtype=uint8 --traversal=scanline --projection=parallel --provider=mpi",
        &o, &r);
  assert_int_equal(r.rc, RF_ARGS_RUN);
  assert_int_equal(o.hints.dtype, RF_DTYPE_UINT8);
  assert_int_equal(o.settings.traversal, RF_TRAVERSAL_SCANLINE);
  assert_string_equal(o.provider, "mpi");
  parse("--volume=v --dtype=uint16 --traversal=spiral --dtype=float32 --tf=ramp:0,1,0.5", &o,
        &r);
  assert_int_equal(r.rc, RF_ARGS_RUN);
  assert_int_equal(o.hints.dtype, RF_DTYPE_FLOAT32);
  assert_int_equal(o.settings.traversal, RF_TRAVERSAL_SPIRAL);
  assert_int_equal(o.settings.fetch_ahead, RF_FETCH_AHEAD_AUTO);
  const char *modes[] = {"auto", "always", "never"};
  for (int m = 0; m < 3; m++) {
    char line[64];
    snprintf(line, sizeof line, "--volume=v --fetch-ahead=%s", modes[m]);
    parse(line, &o, &r);
    assert_int_equal(r.rc, RF_ARGS_RUN);
    assert_int_equal(o.settings.fetch_ahead, (rf_fetch_ahead)m);
  }
}

static void test_help_version(void **state) {
  (void)state;
  rf_render_opts o;
  result r;
  parse("--help", &o, &r);
  assert_int_equal(r.rc, 0);
  assert_string_equal(r.err, "");
  assert_non_null(strstr(r.out, "usage: rf-render"));
  const char *names[] = {"--provider=shm|disk|mpi", "--frames-per-phase=K|auto", "--size=N|WxH",
                         "--no-skip", "--opacity-threshold=A", "--wave=PATTERN", "--drop-cache", "--no-output",
                         "--io-threads=N", "--latency=MS", "--bandwidth=MBS", "--version"};
  for (size_t i = 0; i < sizeof names / sizeof names[0]; i++)
    if (!strstr(r.out, names[i])) fail_msg("--help lacks %s", names[i]);
  parse("-h", &o, &r);
  assert_int_equal(r.rc, 0);
  parse("--volume=v --version --cell=0", &o, &r);
  assert_int_equal(r.rc, 0);
  assert_string_equal(r.out, "rf-render " RF_VERSION_STRING "\n");
  parse("--cell=0 --help", &o, &r);
  assert_int_equal(r.rc, 2);
  assert_string_equal(r.out, "");
}

static const struct {
  const char *line;
  const char *err;
} bad_cases[] = {
    {"--cell=0", "--cell: '0' is not an integer in [2, 1024]"},
    {"--cell=1", "--cell: '1' is not an integer in [2, 1024]"},
    {"--cell=1025", "--cell: '1025' is not an integer in [2, 1024]"},
    {"--cell=abc", "--cell: 'abc' is not an integer in [2, 1024]"},
    {"--cell=16x", "--cell: '16x' is not an integer in [2, 1024]"},
    {"--cell=1e1", "--cell: '1e1' is not an integer in [2, 1024]"},
    {"--cell=", "--cell: '' is not an integer in [2, 1024]"},
    {"--cell=99999999999999999999", "--cell: '99999999999999999999' is not an integer in [2, 1024]"},
    {"--cell=-9223372036854775809", "--cell: '-9223372036854775809' is not an integer in [2, 1024]"},
    {"--cell=4294967312", "--cell: '4294967312' is not an integer in [2, 1024]"},
    {"--cell", "--cell: missing value (--cell=N)"},
    {"--cell --quiet", "--cell: missing value (--cell=N)"},
    {"--cache=0", "--cache: '0' is not an integer in [1, 16777216]"},
    {"--workers=0", "--workers: '0' is not an integer in [1, 4096]"},
    {"--workers=-2", "--workers: '-2' is not an integer in [1, 4096]"},
    {"--stripe=0", "--stripe: '0' is not 'auto' or an integer in [1, 65536]"},
    {"--stripe=autox", "--stripe: 'autox' is not 'auto' or an integer in [1, 65536]"},
    {"--frames=0", "--frames: '0' is not an integer in [1, 100000]"},
    {"--io-threads=0", "--io-threads: '0' is not an integer in [1, 64]"},
    {"--io-threads=256", "--io-threads: '256' is not an integer in [1, 64]"},
    {"--io-threads=65", "--io-threads: '65' is not an integer in [1, 64]"},
    {"--opacity-threshold=1e-300", "--opacity-threshold: '1e-300' is too small: as a float opacity it is 0"},
    {"--memory=0", "--memory: '0' is not a size from 1M to 1024P (a number of bytes, or with K, M, G or T)"},
    {"--memory=512K", "--memory: '512K' is not a size from 1M to 1024P (a number of bytes, or with K, M, G or T)"},
    {"--memory=4Q", "--memory: '4Q' is not a size from 1M to 1024P (a number of bytes, or with K, M, G or T)"},
    {"--memory=-4G", "--memory: '-4G' is not a size from 1M to 1024P (a number of bytes, or with K, M, G or T)"},
    {"--memory=nanG", "--memory: 'nanG' is not a size from 1M to 1024P (a number of bytes, or with K, M, G or T)"},
    {"--traversal=scanline --wave=w%d.png", "--wave: only the ray-front has wave layers (--traversal=scanline casts one ray at a time)"},
    {"--wave=w%d.png --traversal=hilbert", "--wave: only the ray-front has wave layers (--traversal=hilbert casts one ray at a time)"},
    {"--seed=-1", "--seed: '-1' is not an integer in [0, 2^64)"},
    {"--seed=18446744073709551616", "--seed: '18446744073709551616' is not an integer in [0, 2^64)"},
    {"--seed=1.5", "--seed: '1.5' is not an integer in [0, 2^64)"},
    {"--seed=", "--seed: '' is not an integer in [0, 2^64)"},
    {"--bogus", "unknown option '--bogus' (see rf-render --help)"},
    {"--bogus=3", "unknown option '--bogus' (see rf-render --help)"},
    {"--Cell=8", "unknown option '--Cell' (see rf-render --help)"},
    {"--", "unexpected argument '--' (see rf-render --help)"},
    {"foo", "unexpected argument 'foo' (see rf-render --help)"},
    {"-x", "unexpected argument '-x' (see rf-render --help)"},
    {"--quiet=1", "--quiet: '1' given, but the option takes no value"},
    {"--shading=yes", "--shading: 'yes' given, but the option takes no value"},
    {"--zoom=nan", "--zoom: 'nan' is not a number in (0, 1000]"},
    {"--zoom=inf", "--zoom: 'inf' is not a number in (0, 1000]"},
    {"--zoom=0", "--zoom: '0' is not a number in (0, 1000]"},
    {"--zoom=-1", "--zoom: '-1' is not a number in (0, 1000]"},
    {"--zoom=1e400", "--zoom: '1e400' is not a number in (0, 1000]"},
    {"--zoom=2x", "--zoom: '2x' is not a number in (0, 1000]"},
    {"--zoom=", "--zoom: '' is not a number in (0, 1000]"},
    {"--elevation=90", "--elevation: '90' is not a number in (-90, 90)"},
    {"--elevation=-90", "--elevation: '-90' is not a number in (-90, 90)"},
    {"--fov=0", "--fov: '0' is not a number in [0.001, 180)"},
    {"--fov=180", "--fov: '180' is not a number in [0.001, 180)"},
    {"--fov=1e-6", "--fov: '1e-6' is not a number in [0.001, 180)"},
    {"--fov=1e-300", "--fov: '1e-300' is not a number in [0.001, 180)"},
    {"--azimuth=nan", "--azimuth: 'nan' is not a finite number"},
    {"--azimuth=-inf", "--azimuth: '-inf' is not a finite number"},
    {"--rotate=400", "--rotate: '400' is not a number in [-360, 360]"},
    {"--step=0", "--step: '0' is not a number > 0"},
    {"--step=-0.5", "--step: '-0.5' is not a number > 0"},
    {"--step=infinity", "--step: 'infinity' is not a number > 0"},
    {"--opacity-threshold=0", "--opacity-threshold: '0' is not a number in (0, 1]"},
    {"--opacity-threshold=1.5", "--opacity-threshold: '1.5' is not a number in (0, 1]"},
    {"--latency=-1", "--latency: '-1' is not a number in [0, 1000000]"},
    {"--bandwidth=-1", "--bandwidth: '-1' is not a number in [0, 1000000000]"},
    {"--dims=1,2", "--dims: '1,2' is not 3 comma-separated numbers"},
    {"--dims=1,2,3,4", "--dims: '1,2,3,4' is not 3 comma-separated numbers"},
    {"--dims=0,1,1", "--dims: '0,1,1' is not an integer in [1, 2147483647]"},
    {"--dims=1,,1", "--dims: '1,,1' is not an integer in [1, 2147483647]"},
    {"--dims=4,4,4x", "--dims: '4,4,4x' is not an integer in [1, 2147483647]"},
    {"--dims=4,4,3000000000", "--dims: '4,4,3000000000' is not an integer in [1, 2147483647]"},
    {"--dtype=int8", "--dtype: 'int8' is not one of uint8, uint16, int16, float32"},
    {"--dtype=uchar", "--dtype: 'uchar' is not one of uint8, uint16, int16, float32"},
    {"--spacing=1,0,1", "--spacing: '1,0,1' is not a number in [1e-06, 1000000]"},
    {"--spacing=1,nan,1", "--spacing: '1,nan,1' is not a number in [1e-06, 1000000]"},
    {"--spacing=1e-300,1,1", "--spacing: '1e-300,1,1' is not a number in [1e-06, 1000000]"},
    {"--spacing=1,1,2e6", "--spacing: '1,1,2e6' is not a number in [1e-06, 1000000]"},
    {"--spacing=1,1", "--spacing: '1,1' is not 3 comma-separated numbers"},
    {"--range=5,5", "--range: '5,5' needs LO < HI"},
    {"--range=6,5", "--range: '6,5' needs LO < HI"},
    {"--range=1", "--range: '1' is not 2 comma-separated numbers"},
    {"--range=0,nan", "--range: '0,nan' is not a finite number"},
    {"--range=0,1e-300", "--range: '0,1e-300' is too narrow or too wide for float values"},
    {"--size=0", "--size: '0' is not N or WxH with integers in [1, 16384]"},
    {"--size=100x", "--size: '100x' is not N or WxH with integers in [1, 16384]"},
    {"--size=x100", "--size: 'x100' is not N or WxH with integers in [1, 16384]"},
    {"--size=100x0", "--size: '100x0' is not N or WxH with integers in [1, 16384]"},
    {"--size=20000", "--size: '20000' is not N or WxH with integers in [1, 16384]"},
    {"--size=10x10x10", "--size: '10x10x10' is not N or WxH with integers in [1, 16384]"},
    {"--size=10X10", "--size: '10X10' is not N or WxH with integers in [1, 16384]"},
    {"--frames-per-phase=0", "--frames-per-phase: '0' is not 'auto' or an integer in [1, 100000]"},
    {"--frames-per-phase=Auto", "--frames-per-phase: 'Auto' is not 'auto' or an integer in [1, 100000]"},
    {"--traversal=zigzag", "--traversal: 'zigzag' is not one of rayfront, scanline, spiral, hilbert"},
    {"--projection=ortho", "--projection: 'ortho' is not one of parallel, perspective"},
    {"--fetch-ahead=sometimes", "--fetch-ahead: 'sometimes' is not one of auto, always, never"},
    {"--fetch-ahead=", "--fetch-ahead: '' is not one of auto, always, never"},
    {"--provider=tcp", "--provider: 'tcp' is not one of shm, disk, mpi"},
    {"--tf=ramp:1,0,1", "--tf: transfer function 'ramp:1,0,1': want 0 <= A < B <= 1"},
    {"--tf=ramp:0.1,0.9,nan", "--tf: transfer function 'ramp:0.1,0.9,nan': K is not a finite number"},
    {"--tf=nonsense", "--tf: unknown transfer function 'nonsense' (want ramp:A,B,K, head, "
                      "spheres, transparent, file:PATH or PATH.json[#PRESET])"},
    {"--tf=/no/such/tf.json", "--tf: /no/such/tf.json: cannot open: No such file or directory"},
    {"--volume=", "--volume: '' is empty"},
    {"--stats=", "--stats: '' is empty"},
    {"--frames=3 --output=a.png", "--output: 'a.png' needs one %d-style conversion for 3 frames"},
    {"--frames=3 --output=a%d%d.png", "--output: 'a%d%d.png' may hold only one %d-style conversion (write %% for a literal %)"},
    {"--frames=3 --output=a%s.png", "--output: 'a%s.png' may hold only one %d-style conversion (write %% for a literal %)"},
    {"--frames=3 --output=a%ld.png", "--output: 'a%ld.png' may hold only one %d-style conversion (write %% for a literal %)"},
    {"--frames=3 --output=a%*d.png", "--output: 'a%*d.png' may hold only one %d-style conversion (write %% for a literal %)"},
    {"--frames=3 --output=a%100d.png", "--output: 'a%100d.png' may hold only one %d-style conversion (write %% for a literal %)"},
    {"--frames=3 --output=a%n.png", "--output: 'a%n.png' may hold only one %d-style conversion (write %% for a literal %)"},
    {"--frames=3 --output=a%", "--output: 'a%' may hold only one %d-style conversion (write %% for a literal %)"},
    {"--output=a%s.png", "--output: 'a%s.png' may hold only one %d-style conversion (write %% for a literal %)"},
    {"--wave=w.png", "--wave: 'w.png' needs one %d-style conversion for the layer number"},
    {"--wave=w%d-%d.png", "--wave: 'w%d-%d.png' may hold only one %d-style conversion (write %% for a literal %)"},
};

static void expect_line(const char *line, const char *want, int with_volume) {
  rf_render_opts o;
  result r;
  char full[512], want_line[512];
  snprintf(full, sizeof full, "%s%s", with_volume ? "--volume=v " : "", line);
  parse(full, &o, &r);
  snprintf(want_line, sizeof want_line, "rf-render: %s\n", want);
  if (r.rc != 2) fail_msg("'%s': rc %d, want 2 (err '%s')", full, r.rc, r.err);
  if (strcmp(r.err, want_line) != 0) fail_msg("'%s':\n got  %s want %s", full, r.err, want_line);
  assert_string_equal(r.out, "");
}

static void test_bad(void **state) {
  (void)state;
  for (size_t i = 0; i < sizeof bad_cases / sizeof bad_cases[0]; i++) {
    expect_line(bad_cases[i].line, bad_cases[i].err, 1);
    expect_line(bad_cases[i].line, bad_cases[i].err, 0); /* found before --volume is missed */
  }
  expect_line("", "--volume=PATH is required (see rf-render --help)", 0);
  expect_line("--cell=8 --quiet", "--volume=PATH is required (see rf-render --help)", 0);
  expect_line("--no-output --output=a.png", "--no-output and --output=a.png together: choose one",
              1);
  expect_line("--output=b-%d.png --no-output",
              "--no-output and --output=b-%d.png together: choose one", 1);
}

static void test_pattern_ints(void **state) {
  (void)state;
  assert_int_equal(rf_args_pattern_ints("plain"), 0);
  assert_int_equal(rf_args_pattern_ints("100%%"), 0);
  assert_int_equal(rf_args_pattern_ints("%d"), 1);
  assert_int_equal(rf_args_pattern_ints("f-%03d-%i"), 2);
  assert_int_equal(rf_args_pattern_ints("%#-+ 0 12.34d"), 1); /* flags "#-+ 0 ", width, precision */
  assert_int_equal(rf_args_pattern_ints("%-012.34d"), 1);
  assert_int_equal(rf_args_pattern_ints("%123d"), -1);
  assert_int_equal(rf_args_pattern_ints("%.123d"), -1);
  assert_int_equal(rf_args_pattern_ints("%u"), -1);
  assert_int_equal(rf_args_pattern_ints("%"), -1);
  assert_int_equal(rf_args_pattern_ints("%hd"), -1);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_defaults),    cmocka_unit_test(test_all_options),
      cmocka_unit_test(test_spellings),   cmocka_unit_test(test_help_version),
      cmocka_unit_test(test_bad),         cmocka_unit_test(test_pattern_ints),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
