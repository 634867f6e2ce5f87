# Thin programs over the library. Sections are owned by different areas; keep
# each area's lines in its own block.
rf_render_src = files('rf-render.c', 'args.c', 'output.c', 'run_shm.c')
rf_render_deps = [rayfront_dep]

# --- disk provider (transports/disk) ---
rf_render_cargs = get_variable('rf_render_cargs', [])
rf_render_src += files('run_disk.c')
rf_render_cargs += ['-DRF_HAVE_DISK_RUNNER']

# --- mpi provider (transports/mpi) ---
rf_render_cargs = get_variable('rf_render_cargs', [])
if mpi_dep.found()
  rf_render_src += files('run_mpi.c')
  rf_render_deps += mpi_dep
  rf_render_cargs += ['-DRF_HAVE_MPI_RUNNER']
endif

# --- end of provider blocks ---

rf_render = executable('rf-render', rf_render_src,
  include_directories: inc, dependencies: rf_render_deps, c_args: rf_render_cargs, install: true)
rf_gen = executable('rf-gen', 'rf-gen.c',
  include_directories: inc, dependencies: [rayfront_dep], install: true)

# --- more tools ---
rf_brick = executable('rf-brick', 'rf-brick.c',
  include_directories: inc, dependencies: [rayfront_dep], install: true)
