/* disk-bench: the out-of-core benchmark (not a test; run by
 * bench/disk_bench.sh under `meson benchmark`).
 *
 *   disk-bench make OUT.rfb --size=N [--cell=C] [--threads=T]
 *       stream the head data set into a store (never holding the volume)
 *   disk-bench render disk STORE | shm --size=N  [--cell=C] [--cache-pct=P]
 *       [--workers=W] [--io=T] [--img=S] [--frames=F] [--drop-cache]
 *       render it and print one line of key=value figures, including the
 *       process's peak RSS; make and render are separate processes so the
 *       render's RSS is its own.
 */
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/resource.h>
#include <time.h>

#include "disk/rf_disk.h"
#include "shm/rf_shm.h"

typedef struct opts {
  int64_t size;
  int cell, threads, workers, io, img, frames, drop;
  double cache_pct;
  rf_traversal traversal;
} opts;

static void parse(opts *o, int argc, char **argv, int first) {
  for (int i = first; i < argc; i++) {
    const char *a = argv[i];
    if (!strncmp(a, "--size=", 7)) o->size = atoll(a + 7);
    else if (!strncmp(a, "--cell=", 7)) o->cell = atoi(a + 7);
    else if (!strncmp(a, "--threads=", 10)) o->threads = atoi(a + 10);
    else if (!strncmp(a, "--cache-pct=", 12)) o->cache_pct = atof(a + 12);
    else if (!strncmp(a, "--workers=", 10)) o->workers = atoi(a + 10);
    else if (!strncmp(a, "--io=", 5)) o->io = atoi(a + 5);
    else if (!strncmp(a, "--img=", 6)) o->img = atoi(a + 6);
    else if (!strncmp(a, "--frames=", 9)) o->frames = atoi(a + 9);
    else if (!strcmp(a, "--drop-cache")) o->drop = 1;
    else if (!strncmp(a, "--traversal=", 12)) rf_traversal_parse(a + 12, &o->traversal);
  }
}

static double rf_disk_bench_now(void) {
  struct timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static double peak_rss_mib(void) {
  struct rusage ru;
  getrusage(RUSAGE_SELF, &ru);
  return (double)ru.ru_maxrss / 1024.0;
}

static int make(const char *path, const opts *o) {
  rf_store_writer_settings s;
  char err[512];
  int64_t dims[3] = {o->size, o->size, o->size};
  rf_store_writer_settings_default(&s);
  s.cell = o->cell;
  s.threads = o->threads;
  double t0 = rf_disk_bench_now();
  rf_status st = rf_store_write_dataset(path, RF_DATASET_HEAD, dims, &s, err, sizeof err);
  if (st != RF_OK) return fprintf(stderr, "disk-bench: %s\n", err), 1;
  printf("make size=%lld cell=%d write_s=%.2f peak_rss_mib=%.1f\n", (long long)o->size, o->cell,
         rf_disk_bench_now() - t0, peak_rss_mib());
  return 0;
}

static void settings(rf_render_settings *s, const opts *o, const rf_tf *tf, int64_t cells) {
  rf_render_settings_default(s);
  s->tf = tf;
  s->width = s->height = o->img;
  s->frames = o->frames;
  s->rotate = 1;
  s->step = 1.0;
  s->camera.azimuth = 30;
  s->camera.elevation = 20;
  s->workers = o->workers;
  s->traversal = o->traversal;
  s->cache_cells = (int)(cells * o->cache_pct / 100.0);
  if (s->cache_cells < 1) s->cache_cells = 1;
}

/* Open one provider per worker: disk on the store, or shm over the volume. */
static rf_status open_provs(const opts *o, rf_store *d, rf_shm *shm, rf_provider **pv) {
  rf_status st = RF_OK;
  for (int w = 0; st == RF_OK && w < o->workers; w++) {
    if (d) {
      rf_disk_config c;
      rf_disk_config_default(&c);
      c.store = d;
      c.io_threads = o->io;
      st = rf_provider_open(&pv[w], &rf_disk_methods, &c);
    } else {
      rf_shm_config c = {shm, w};
      st = rf_provider_open(&pv[w], &rf_shm_methods, &c);
    }
  }
  return st;
}

typedef struct gen_part {
  const int64_t *dims;
  int64_t z0, nz;
  uint8_t *out;
  rf_status st;
} gen_part;

static void *gen_part_run(void *p) {
  gen_part *g = p;
  g->st = rf_dataset_slab(RF_DATASET_HEAD, g->dims, g->z0, g->nz, g->out);
  return NULL;
}

/* The whole head volume, generated on two threads (the generator is slow). */
static rf_status gen_volume(const int64_t dims[3], uint8_t *out) {
  int64_t half = dims[2] / 2;
  size_t plane = (size_t)dims[0] * (size_t)dims[1];
  gen_part a = {dims, 0, half, out, RF_OK}, b = {dims, half, dims[2] - half, out + plane * (size_t)half, RF_OK};
  pthread_t t;
  int started = pthread_create(&t, NULL, gen_part_run, &b) == 0;
  gen_part_run(&a);
  if (started) pthread_join(t, NULL);
  else gen_part_run(&b);
  return a.st != RF_OK ? a.st : b.st;
}

static rf_status make_shm(const opts *o, rf_shm **shm) {
  rf_volume_info in = {{o->size, o->size, o->size}, {1, 1, 1}, RF_DTYPE_UINT8};
  rf_volume *v = NULL;
  rf_status st = rf_volume_create(&v, &in);
  if (st == RF_OK) st = gen_volume(in.dims, rf_volume_data(v));
  if (st == RF_OK) st = rf_shm_create(shm, v, o->cell, o->workers, 1);
  rf_volume_close(&v);
  return st;
}

static void report(const char *prov, const opts *o, const rf_render_settings *s, int64_t cells,
                   const rf_worker_stats *pw, double wall) {
  rf_worker_stats t;
  memset(&t, 0, sizeof t);
  for (int w = 0; w < o->workers; w++) rf_worker_stats_add(&t, &pw[w]);
  printf("render provider=%s traversal=%s size=%lld cell=%d cells_total=%lld cache_cells=%d workers=%d io=%d "
         "img=%d frames=%d cells_needed=%llu fetches=%llu refetches=%llu decompressions=%llu "
         "bytes_read=%llu read_calls=%llu wall_s=%.2f render_s=%.2f stall_s=%.2f "
         "peak_cache_mib=%.1f peak_rss_mib=%.1f\n",
         prov, rf_traversal_name(s->traversal), (long long)o->size, o->cell, (long long)cells, s->cache_cells, o->workers, o->io,
         o->img, o->frames, (unsigned long long)t.cells_needed, (unsigned long long)t.fetches,
         (unsigned long long)t.refetches, (unsigned long long)t.decompressions,
         (unsigned long long)t.bytes_read, (unsigned long long)t.read_calls, wall, t.render_s,
         t.stall_s, (double)t.peak_cache_bytes / 1048576.0, peak_rss_mib());
}

/* Where the I/O threads' time went, summed over every worker's provider. */
static void report_io(const opts *o, rf_provider **pv) {
  double io = 0, dec = 0;
  for (int w = 0; w < o->workers; w++) {
    rf_disk_provider_stats ps;
    if (rf_provider_control(pv[w], RF_PROVIDER_CTL_BACKEND_STATS, &ps) != RF_OK) continue;
    io += ps.io_s;
    dec += ps.decode_s;
  }
  printf("io threads: pread_s=%.2f decode_s=%.2f (summed over threads)\n", io, dec);
}

static int render(int argc, char **argv, opts *o) {
  rf_store *d = NULL;
  rf_shm *shm = NULL;
  rf_provider *pv[64] = {0};
  rf_worker_stats pw[64];
  rf_image *img = NULL;
  rf_tf *tf = NULL;
  rf_render_settings s;
  char err[512] = "";
  int is_disk = argc > 2 && !strcmp(argv[2], "disk");
  rf_status st = RF_OK;
  if (is_disk) {
    if (argc < 4) return fprintf(stderr, "disk-bench: render disk STORE\n"), 2;
    st = rf_store_open(&d, argv[3], NULL, err, sizeof err);
    if (st == RF_OK && o->drop) st = rf_store_drop_cache(d);
  } else {
    st = make_shm(o, &shm);
  }
  const rf_grid *g = d ? rf_store_grid(d) : shm ? rf_shm_grid(shm) : NULL;
  if (st == RF_OK) st = rf_tf_parse("ramp:0.1,0.9,0.5", &tf, err, sizeof err);
  if (st == RF_OK) st = rf_tf_set_range(tf, 0, 255);
  if (st == RF_OK) st = rf_tf_prepare(tf, 1.0);
  if (st == RF_OK) settings(&s, o, tf, g->cells_total);
  if (st == RF_OK) st = open_provs(o, d, shm, pv);
  if (st == RF_OK) st = rf_image_create(&img, o->img, o->img, o->frames);
  double t0 = rf_disk_bench_now();
  if (st == RF_OK) st = rf_render_threads(&s, pv, img, pw);
  double wall = rf_disk_bench_now() - t0;
  if (st == RF_OK) {
    report(is_disk ? "disk" : "shm", o, &s, g->cells_total, pw, wall);
    if (d) report_io(o, pv);
  } else {
    fprintf(stderr, "disk-bench: %s\n", err[0] ? err : rf_strerror(st));
  }
  for (int w = 0; w < 64; w++) rf_provider_close(&pv[w]);
  rf_image_close(&img);
  rf_tf_close(&tf);
  rf_shm_close(&shm);
  rf_store_close(&d);
  return st == RF_OK ? 0 : 1;
}

int main(int argc, char **argv) {
  opts o = {.size = 256, .cell = 32, .threads = 0, .workers = 2, .io = 2, .img = 512,
            .frames = 2, .cache_pct = 1.0};
  if (argc < 2) return fprintf(stderr, "usage: disk-bench make|render ...\n"), 2;
  parse(&o, argc, argv, 2);
  if (o.workers < 1 || o.workers > 64) o.workers = 2;
  if (!strcmp(argv[1], "make") && argc > 2) return make(argv[2], &o);
  if (!strcmp(argv[1], "render")) return render(argc, argv, &o);
  return fprintf(stderr, "disk-bench: unknown command\n"), 2;
}
