/* rf_mpi.h compiles on its own, included first, as C and as C++. */
#include <rf_mpi.h>

int main(void) { return rf_mpi_methods.version == RF_PROVIDER_VERSION ? 0 : 1; }
