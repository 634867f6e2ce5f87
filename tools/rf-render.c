/* rf-render: parse the command line (args.c) and hand the run to the
 * runner of the back-end the registry names (rf_provider_find): threads in
 * this process (run_threads.c) or one process per MPI rank (run_mpi.c).
 * Exit codes: 0 done, 1 an error while running (one line on stderr, no
 * partial output file), 2 a bad command line.
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#ifdef __GLIBC__
#include <malloc.h>
#endif

#include "args.h"
#include "levels.h"
#include "output.h"
#include "paths.h"

/* Ranks the launcher started this process among (1 without one). */
static int launched_ranks(void) {
  static const char *const vars[] = {"OMPI_COMM_WORLD_SIZE", "PMI_SIZE"};
  for (size_t i = 0; i < sizeof vars / sizeof vars[0]; i++) {
    const char *v = getenv(vars[i]);
    if (v && *v) return atoi(v);
  }
  return 1;
}

static int run(const rf_render_opts *o) {
  const rf_provider_entry *e = rf_provider_find(o->provider);
  if (!e) return rf_out_fail("--provider=%s: unknown provider", o->provider);
  /* Ranks check the outputs once MPI is up, so that they all exit together
   * (a rank that left before MPI_Init would have mpirun kill the others
   * before the first could say why). */
  if (e->one_worker_per_process) return rf_tool_run_ranks(o, e);
  /* A threads provider under mpirun beside ranks on --provider=mpi: take
   * part in their start-up check, so that all stop instead of hanging. */
  if (launched_ranks() > 1 && rf_tool_ranks_check(o) != 0) return 1;
  int rc = rf_out_check_outputs(o);
  return rc ? rc : rf_tool_run_threads(o, e);
}

/* A non-negative integer from the environment, else -1. */
static long env_int(const char *name) {
  const char *v = getenv(name);
  char *end;
  if (!v || !*v) return -1;
  long n = strtol(v, &end, 10);
  return *end || n < 0 ? -1 : n;
}

/* Launched by mpirun for --provider=mpi, every rank parses the same argv
 * and one line is enough: only the first rank reports. That needs the
 * launcher's rank and size (OpenMPI, PMIx, PMI), a job of more than one
 * rank and the MPI provider on the command line; a rank variable left in
 * the environment alone silences nothing. */
static int quiet_rank(int argc, char **argv) {
  static const char *const vars[][2] = {{"OMPI_COMM_WORLD_RANK", "OMPI_COMM_WORLD_SIZE"},
                                        {"PMIX_RANK", "PMIX_SIZE"},
                                        {"PMI_RANK", "PMI_SIZE"}};
  int mpi = 0;
  for (int i = 1; i < argc; i++)
    mpi |= strcmp(argv[i], "--provider=mpi") == 0 ||
           (strcmp(argv[i], "--provider") == 0 && i + 1 < argc && strcmp(argv[i + 1], "mpi") == 0);
  for (size_t i = 0; mpi && i < sizeof vars / sizeof vars[0]; i++) {
    long rank = env_int(vars[i][0]), size = env_int(vars[i][1]);
    if (rank >= 0 && size > 1 && rank < size) return rank != 0;
  }
  return 0;
}

/* One run loads a volume, then renders. With one malloc arena and no
 * mmap'd or trimmed blocks below 64 MiB, the render's ray arrays reuse the
 * pages the loading freed, instead of each worker's first phase writing to
 * fresh ones, which the kernel must fault in and zero (docs/BENCHMARKS.md,
 * "A render's first phase"). The engine's threads allocate once a phase,
 * so one arena costs no contention. */
static void malloc_policy(void) {
#ifdef __GLIBC__
  (void)mallopt(M_ARENA_MAX, 1);
  (void)mallopt(M_MMAP_THRESHOLD, 64 << 20);
  (void)mallopt(M_TRIM_THRESHOLD, 256 << 20);
#endif
}

int main(int argc, char **argv) {
  malloc_policy();
  rf_render_settings engine;
  rf_render_opts o;
  rf_render_settings_default(&engine);
  rf_args_defaults(&o, &engine);
  FILE *err = stderr, *devnull = NULL;
  int quiet = quiet_rank(argc, argv);
  if (quiet && (devnull = fopen("/dev/null", "w")) != NULL) err = devnull;
  int rc = rf_args_parse(&o, argc, argv, devnull ? devnull : stdout, err);
  if (devnull) fclose(devnull);
  if (rc != RF_ARGS_RUN) return rc;
  /* --level against the input's levels; auto picked for the view. */
  if (rf_tool_resolve_level(&o) != 0) return 1;
  /* Ctrl-C or a kill: no temporary and no wave image of this run is left. */
  rf_tool_cleanup_on_signals(rf_out_wave_cleanup);
  rc = run(&o);
  if (rc != 0) rf_out_wave_cleanup();
  return rc;
}
