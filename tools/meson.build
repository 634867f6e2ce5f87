# Thin programs over the library. Sections are owned by different areas; keep
# each area's lines in its own block.
rf_render_src = files('rf-render.c', 'args.c', 'output.c', 'paths.c', 'run_threads.c', 'levels.c')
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
rf_brick = executable('rf-brick', 'rf-brick.c', 'paths.c', 'levels.c',
  include_directories: inc, dependencies: [rayfront_dep], install: true)

# --- rf-view: the web viewer (libmicrohttpd); the page embedded at build time ---
microhttpd_dep = dependency('libmicrohttpd', required: get_option('viewer'))
rf_view = disabler()
if microhttpd_dep.found()
  view_page = files('rf-view/index.html', 'rf-view/view.css', 'rf-view/view.js')
  view_assets_c = custom_target('view_assets',
    input: ['rf-view/embed.py'] + view_page,
    output: 'view_assets.c',
    command: [import('python').find_installation(), '@INPUT@', '@OUTPUT@'])
  rf_view = executable('rf-view',
    'rf-view.c', 'view_http.c', 'view_params.c', 'args.c', 'output.c', 'paths.c', 'levels.c',
    view_assets_c,
    include_directories: inc, dependencies: [rayfront_dep, microhttpd_dep], install: true)
endif
