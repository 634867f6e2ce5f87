/* rf-render's parsed command line and the per-provider runners it dispatches
 * to. Each provider's runner lives in its own file (run_shm.c, run_disk.c,
 * run_mpi.c) and shares the output helpers of output.c. */
#ifndef RF_TOOLS_RENDER_OPTS_H
#define RF_TOOLS_RENDER_OPTS_H

#include <stdint.h>

#include "rayfront/rayfront.h"

typedef struct rf_render_opts {
  const char *provider;      /* "shm", "disk", "mpi" */
  const char *volume;        /* --volume=PATH */
  rf_read_hints hints;       /* --dims, --dtype, --spacing, --level (hints.level) */
  int level_auto;            /* --level=auto: rf_tool_resolve_level picks hints.level */
  int step_given;            /* --step was given; else half the smallest spacing of the
                              * level rendered (rf_tool_default_step) */
  int shadow_level_auto;     /* --shadow-level=auto (the default): rf_tool_shadow_levels */
  int shadow_res_given;      /* --shadow-res was given */
  int shadow_level_want;     /* auto: the level the volume's size asks for, */
  int shadow_level_cap;      /* and the coarsest the provider can serve of it */
  int cell;                  /* --cell=N (16) */
  int cell_given;            /* --cell was on the command line */
  int cache;                 /* --cache=CELLS (64) */
  int workers;               /* --workers=N (cores) */
  const char *tf_spec;       /* --tf=... (ramp:0.1,0.9,1) */
  int have_range;            /* --range=LO,HI */
  double range[2];
  int frames_per_phase_auto; /* --frames-per-phase=auto */
  rf_render_settings settings; /* everything the engine takes; tf set by runner */
  const char *output;        /* --output=PATTERN (frame-%03d.png), NULL with --no-output */
  int no_output;             /* --no-output: write no frames (timing runs) */
  const char *stats;         /* --stats=FILE or NULL */
  const char *wave;          /* --wave=PATTERN: partial image after every layer */
  int quiet;                 /* --quiet */
  int progress;              /* stderr is a terminal and not quiet */
  int drop_cache;            /* --drop-cache: posix_fadvise the store away (disk) */
  int io_threads;            /* --io-threads=N (disk) */
  uint64_t memory;           /* --memory=SIZE in bytes; 0: the default (half the RAM) */
  double latency_ms;         /* --latency=MS added per remote fetch (mpi) */
  double bandwidth_mbs;      /* --bandwidth=MB/s cap per remote fetch (mpi), 0 = none */
} rf_render_opts;

/* Each runner renders, writes the frames and stats, prints a one-line summary
 * unless quiet, and returns the process exit code (0 success, 1 error after
 * printing one line "rf-render: ..." on stderr). */
/* Workers as threads of this process, through the entry's source
 * (run_threads.c). */
int rf_tool_run_threads(const rf_render_opts *o, const rf_provider_entry *e);
/* Workers as processes, one per rank under mpirun (run_mpi.c; run_nompi.c in
 * a build without librayfront-mpi). */
int rf_tool_run_ranks(const rf_render_opts *o, const rf_provider_entry *e);
/* Under a launcher with several ranks but a provider of threads (shm, disk):
 * join the ranks' start-up agreement on the settings (MPI_Init, compare,
 * MPI_Finalize), so that ranks that run --provider=mpi are refused instead
 * of waiting for this one forever. 0: every rank agrees, go on; 1: refused
 * (rank 0 printed the line). A build without MPI returns 0. */
int rf_tool_ranks_check(const rf_render_opts *o);

#endif
