# The back-ends. shm and disk are part of librayfront (no dependency beyond
# the core's); mpi is its own library, librayfront-mpi (see the top-level
# meson.build), so a shm- or disk-only user never links OpenMPI.
subdir('shm')
subdir('disk')
