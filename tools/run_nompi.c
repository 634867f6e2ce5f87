/* rf-render's ranks runner in a build without librayfront-mpi (chosen by
 * tools/meson.build): the registry still names mpi, so say why it cannot
 * run. */
#include "output.h"

int rf_tool_ranks_check(const rf_render_opts *o) {
  (void)o;
  return 0;
}

int rf_tool_run_ranks(const rf_render_opts *o, const rf_provider_entry *e) {
  (void)o;
  return rf_out_fail("--provider=%s: this build has no MPI support", e->name);
}
