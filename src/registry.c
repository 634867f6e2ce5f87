/* The registry of back-ends: name -> entry (rayfront/provider.h). Tools and
 * bindings pick a provider here instead of naming back-ends in their code.
 * Adding a back-end is one line in `table` (and its entry, defined in the
 * back-end's own directory). */
#include <string.h>

#include "rf_internal.h"

extern const rf_provider_entry rf__shm_entry;
extern const rf_provider_entry rf__disk_entry;

static const rf_provider_entry mpi_entry = {
    .name = "mpi",
    .summary = "MPI remote fetch, one worker per rank, under mpirun (librayfront-mpi)",
    .one_worker_per_process = 1,
};

static const rf_provider_entry *const table[] = {&rf__shm_entry, &rf__disk_entry, &mpi_entry};

const rf_provider_entry *rf_provider_entry_at(int i) {
  if (i < 0 || i >= (int)(sizeof table / sizeof table[0])) return NULL;
  return table[i];
}

const rf_provider_entry *rf_provider_find(const char *name) {
  for (int i = 0; name && rf_provider_entry_at(i); i++)
    if (strcmp(table[i]->name, name) == 0) return table[i];
  return NULL;
}
