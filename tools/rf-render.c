/* rf-render: parse the command line (args.c) and hand the run to the
 * runner of the back-end the registry names (rf_provider_find): threads in
 * this process (run_threads.c) or one process per MPI rank (run_mpi.c).
 * Exit codes: 0 done, 1 an error while running (one line on stderr, no
 * partial output file), 2 a bad command line.
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "args.h"
#include "output.h"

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
  if (e->one_worker_per_process) return rf_tool_run_ranks(o, e);
  /* A threads provider under mpirun beside ranks on --provider=mpi: take
   * part in their start-up check, so that all stop instead of hanging. */
  if (launched_ranks() > 1 && rf_tool_ranks_check(o) != 0) return 1;
  return rf_tool_run_threads(o, e);
}

/* Under a launcher (mpirun sets one of these), only the first rank reports a
 * bad command line: every rank parses the same argv, and one line is enough. */
static int quiet_rank(void) {
  static const char *const vars[] = {"OMPI_COMM_WORLD_RANK", "PMIX_RANK", "PMI_RANK"};
  for (size_t i = 0; i < sizeof vars / sizeof vars[0]; i++) {
    const char *v = getenv(vars[i]);
    if (v && *v) return strcmp(v, "0") != 0;
  }
  return 0;
}

int main(int argc, char **argv) {
  rf_render_settings engine;
  rf_render_opts o;
  rf_render_settings_default(&engine);
  rf_args_defaults(&o, &engine);
  FILE *err = stderr, *devnull = NULL;
  if (quiet_rank() && (devnull = fopen("/dev/null", "w")) != NULL) err = devnull;
  int rc = rf_args_parse(&o, argc, argv, devnull ? devnull : stdout, err);
  if (devnull) fclose(devnull);
  if (rc != RF_ARGS_RUN) return rc;
  return run(&o);
}
