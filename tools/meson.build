# Thin programs over the library. Sections are owned by different areas; keep
# each area's lines in its own block.
rf_render_src = files('rf-render.c', 'args.c', 'output.c', 'run_threads.c')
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
rf_gen = executable('rf-gen', 'rf-gen.c',
  include_directories: inc, dependencies: [rayfront_dep], install: true)

# --- more tools ---
rf_brick = executable('rf-brick', 'rf-brick.c',
  include_directories: inc, dependencies: [rayfront_dep], install: true)
# The out-of-core benchmark (meson benchmark, not a test).
disk_bench = executable('disk-bench', 'disk-bench.c',
  include_directories: inc, dependencies: [rayfront_dep])
benchmark('disk_1024', find_program('disk_bench.sh'), args: [disk_bench],
  timeout: 3600)
# rf-bench: the paper's experiments (Python 3 + python3-matplotlib), copied next to
# rf-render in the build dir (so it finds it there) and installed into bindir.
rf_bench = configure_file(input: 'rf-bench', output: 'rf-bench', copy: true,
  install: true, install_dir: get_option('bindir'), install_mode: 'rwxr-xr-x')
