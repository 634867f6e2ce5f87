/* Output helpers shared by rf-render's runners (run_threads.c, run_mpi.c):
 * output checks, the memory plan, the transfer function, the progress bar,
 * wave and phase hooks, PNG frames, the stats file and the summary line.
 *
 * Functions returning int return 0 on success or 1 (the exit code) after
 * printing one line "rf-render: ..." on stderr.
 */
#ifndef RF_TOOLS_OUTPUT_H
#define RF_TOOLS_OUTPUT_H

#include <pthread.h>
#include <stdatomic.h>

#include "render_opts.h"

/* Monotonic seconds. */
double rf_out_now(void);

/* Print "rf-render: <message>" on stderr; returns 1. */
int rf_out_fail(const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 1, 2)))
#endif
    ;

/* Before anything is read or written: every frame path of o->output, the
 * stats file and the first wave image must be writable destinations
 * (rf_output_check), none the same file as the volume or as another output. */
int rf_out_check_outputs(const rf_render_opts *o);

/* --memory's default: half the machine's physical RAM. */
uint64_t rf_out_default_memory(void);
/* Fit the render into limit bytes: local_workers' cache slots (at most
 * min(cache, cells) stored cells each) and ray state for a phase, plus the
 * frames held (two phases' worth if streamed, else all). With automatic
 * frames per phase, lowers s->frames_per_phase until it fits; 1 (after one
 * line) when even one frame per phase does not fit. */
int rf_out_plan_memory(const rf_render_opts *o, rf_render_settings *s, const rf_grid *g,
                       int local_workers, int streamed, uint64_t limit);

/* Build the transfer function of o->tf_spec. Its value range is --range if
 * given, else the spec's own (presets: [0, 255]; a file's "range"), else the
 * data's [dmin, dmax] (a constant volume gets [dmin, dmin + 1]). Prepared for
 * o->settings.step, which must keep a ray of grid g below 2e9 samples.
 * *out is owned by the caller. */
int rf_out_tf(const rf_render_opts *o, const rf_grid *g, double dmin, double dmax, rf_tf **out);

/* Write a wave image (frame of img) to path, remembering it for
 * rf_out_wave_cleanup if this run creates it. 0, or 1 after one line. */
int rf_out_wave_write(const rf_image *img, int frame, const char *path);
/* Remove the wave images this run created. Async-signal-safe. */
void rf_out_wave_cleanup(void);

/* The render hooks: a progress bar on stderr (o->progress) and the wave
 * images (o->wave). Not to be copied once initialised. */
typedef struct rf_out_hooks {
  const rf_render_opts *o;
  rf_image *img;
  int workers;                 /* total workers: size of the progress arrays */
  _Atomic uint64_t *done, *total;
  pthread_mutex_t draw_lock;
  int drawn;                   /* permille last drawn, -1 if none */
  int have_lock;
  int wave_writer;             /* the worker that writes wave images, -1: none */
  int have_barrier;
  pthread_barrier_t barrier;   /* the workers of this process */
  atomic_int wave_failed;
  int wave_serial;             /* wave images written (the file number) */
  atomic_int frames_failed;    /* a frame could not be written */
  int frames_written;          /* by the frame writer */
  /* The frame writer: on_phase hands each completed phase's frames to this
   * thread and returns, so the workers do not wait for the PNG encoding;
   * it writes and frees them in order. Under wlock: frames [0, announced)
   * are complete, [0, frames_written) written; on_phase waits while a
   * phase before the one it announces is not yet written (at most one
   * phase's frames wait). */
  int have_writer;
  pthread_t writer;
  pthread_mutex_t wlock;
  pthread_cond_t wcond;
  int announced, no_more;
} rf_out_hooks;

/* Set s->on_progress / s->on_layer / s->user as o asks, and with o->output
 * and a wave_writer >= 0 (threads in this process) s->on_phase: each phase's
 * frames written when the phase completes (by the frame writer, a thread of
 * its own), then released. local_workers is the
 * number of worker threads in this process (they meet at a barrier after
 * every wave layer); wave_writer the worker that writes the wave image of
 * each layer (the partial image of the phase's first frame, to o->wave
 * formatted with a layer number counted from 0 over the whole run), or -1.
 * img is borrowed. */
int rf_out_hooks_init(rf_out_hooks *h, const rf_render_opts *o, rf_render_settings *s,
                      rf_image *img, int local_workers, int wave_writer);
/* Clear the progress bar and release the hooks' resources; accepts a zeroed
 * h. Returns 1 if a hook failed (its line is printed already: the render's
 * own error need not be), else 0. */
int rf_out_hooks_finish(rf_out_hooks *h);

/* Render with rf_render_threads on one provider per worker (shm, disk):
 * create *img, set s->tf = tf, check the settings, run with the progress and
 * wave hooks. Returns 0 on success; 1 when the failure is already reported
 * (one line printed); -1 when the render itself failed with *status, for the
 * caller to explain. */
int rf_out_render_threads(const rf_render_opts *o, rf_render_settings *s, const rf_tf *tf,
                          rf_provider **provs, int workers, rf_image **img,
                          rf_worker_stats *stats, rf_status *status);

/* The run description for the stats file (strings borrowed from o). */
void rf_out_run_info(rf_run_info *run, const rf_render_opts *o, const rf_grid *g);

/* Write every frame of img through o->output (unless frames_written: the
 * phase hook did), the stats (if o->stats, with wall_s = now - t0) and the
 * summary line (unless o->quiet). Frames written before a failure stay. */
int rf_out_results(const rf_render_opts *o, const rf_image *img, const rf_run_info *run,
                   const rf_worker_stats *per_worker, int workers, double t0,
                   int frames_written);

#endif
