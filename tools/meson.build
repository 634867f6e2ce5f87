# Thin programs over the library. Sections are owned by different areas; keep
# each area's lines in its own block.
rf_render_src = files('rf-render.c', 'args.c', 'output.c', 'paths.c', 'run_threads.c')
rf_render_deps = [rayfront_dep]
# The ranks runner: MPI's when librayfront-mpi is built, else one that says so.
if mpi_dep.found()
  rf_render_src += files('run_mpi.c')
  rf_render_deps += rayfront_mpi_dep
else
  rf_render_src += files('run_nompi.c')
endif

rf_render = executable('rf-render', rf_render_src,
  include_directories: inc, dependencies: rf_render_deps, install: true)
rf_gen = executable('rf-gen', 'rf-gen.c', 'paths.c',
  include_directories: inc, dependencies: [rayfront_dep], install: true)

# --- more tools ---
rf_brick = executable('rf-brick', 'rf-brick.c', 'paths.c',
  include_directories: inc, dependencies: [rayfront_dep], install: true)
