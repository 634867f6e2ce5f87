# librayfront-mpi: the MPI remote-fetch provider, one worker per rank
# (rf_mpi.h). Built over librayfront's public API, with its own pkg-config
# file; only a program that uses it links OpenMPI.
rf_mpi_src = files('mpi_load.c', 'mpi_fetch.c', 'mpi_provider.c', 'mpi_render.c',
  'mpi_store.c', 'mpi_levels.c')
# The shared library links librayfront.so and carries its own copy of the
# two helpers of src/base.c. The static one links nothing: a program that
# links it links librayfront too (its .pc says so, and the tools do), so a
# program never holds two copies of the core's globals.
librayfront_mpi_shared = shared_library('rayfront-mpi', rf_mpi_src, files('../../src/base.c'),
  include_directories: inc,
  dependencies: [mpi_dep, m_dep],
  link_with: librayfront.get_shared_lib(),
  c_args: ['-DRF_BUILDING_LIBRARY'],
  gnu_symbol_visibility: 'hidden',
  version: meson.project_version(),
  soversion: '2',
  install: true)
librayfront_mpi_static = static_library('rayfront-mpi', rf_mpi_src,
  include_directories: inc,
  dependencies: [mpi_dep, m_dep],
  c_args: ['-DRF_BUILDING_LIBRARY'],
  gnu_symbol_visibility: 'hidden',
  install: true)
install_headers('rf_mpi.h', subdir: 'rayfront')
# The tools and tests: the static build (it may reach rf__ internals).
rayfront_mpi_dep = declare_dependency(link_with: librayfront_mpi_static,
  dependencies: [rayfront_dep, mpi_dep])
rayfront_mpi_public_dep = declare_dependency(link_with: librayfront_mpi_shared,
  include_directories: include_directories('.'), dependencies: [rayfront_public_dep, mpi_dep])
meson.override_dependency('rayfront-mpi', rayfront_mpi_public_dep)
pkg.generate(librayfront_mpi_shared, name: 'rayfront-mpi',
  description: 'RayFront MPI remote-fetch cell provider',
  requires: ['rayfront'], requires_private: ['ompi-c'],
  subdirs: ['.', 'rayfront'])
