# CMocka tests. Each entry: [name, suites, sources]. Suites: unit (fast),
# image (cross-path image invariants), mpi (under mpirun), slow (experiments).
# Tests link the static library so they may use rf__ internals.
test_env = environment()
test_env.set('RF_TOOLS_DIR', meson.project_build_root() / 'tools')
test_env.set('RF_TESTS_SRC', meson.current_source_dir())
# Reader fixtures written by tifffile, h5py and pydicom (tests/py_fixtures.py)
# through Debian's python3 (its python3-* packages: scripts/quickstart.sh).
fixtures_py = find_program('/usr/bin/python3', required: false)
if fixtures_py.found() and run_command(fixtures_py, '-c', 'import numpy, tifffile, h5py, pydicom',
                                       check: false).returncode() == 0
  test_env.set('RF_PY_FIXTURES', fixtures_py.full_path() + ' ' + meson.current_source_dir() / 'py_fixtures.py')
else
  message('/usr/bin/python3 lacks tifffile, h5py or pydicom: the tests of files they write are skipped')
endif

test_defs = []

# --- engine (core) ---
test_defs += [
  ['engine', ['unit'], files('test_engine.c')],
  ['renderer', ['unit'], files('test_renderer.c')],
  ['coherence', ['image'], files('test_coherence.c'), 300],
  ['phases', ['unit'], files('test_phases.c')],
  ['kernel', ['unit'], files('test_kernel.c')],
  ['invariants', ['image'], files('test_invariants.c'), 300],
  ['faces', ['image'], files('test_faces.c'), 300],
  ['hashes', ['image'], files('test_hashes.c'), 300],
  ['rfb_reader', ['unit'], files('test_rfb_reader.c')],
]
if get_option('slow_tests')
  test_defs += [['experiment_30_frames', ['slow'], files('test_experiment.c'), 600]]
endif

# Every public header compiles on its own (a rule of the public API, after dav1d).
foreach h : ['rayfront.h', 'export.h', 'status.h', 'volume.h', 'grid.h', 'tf.h', 'view.h',
             'image.h', 'output.h', 'stats.h', 'provider.h', 'render.h', 'gen.h', 'store.h', 'renderer.h']
  src = configure_file(input: 'header_alone.c.in', output: 'header_' + h.replace('.', '_') + '.c',
    configuration: {'HEADER': h})
  test('header_' + h.replace('.h', ''), executable('header_' + h.replace('.', '_'), src,
    include_directories: include_directories('../include')), suite: ['unit', 'headers'])
endforeach

# --- readers, volume, gen ---
test_defs += [['readers', ['unit'], files('test_readers.c')]]
test_defs += [['volume', ['unit'], files('test_volume.c')]]
test_defs += [['slabs', ['unit'], files('test_slabs.c')]]
# FIFOs, inflation past the promised voxels, spacing and field-of-view limits.
test_defs += [['inputs', ['unit'], files('test_inputs.c')]]
test_defs += [['gen', ['unit'], files('test_gen.c')]]

# --- ecosystem ---
test_defs += [['nifti', ['unit'], files('test_nifti.c')]]
test_defs += [['metaimage', ['unit'], files('test_metaimage.c')]]
test_defs += [['nrrd_ascii', ['unit'], files('test_nrrd_ascii.c')]]
test_defs += [['tiff', ['unit', 'formats'], files('test_tiff.c')]]
test_defs += [['hdf5', ['unit', 'formats'], files('test_hdf5.c')]]
test_defs += [['zarr', ['unit', 'formats'], files('test_zarr.c')]]
test_defs += [['dicom', ['unit', 'formats'], files('test_dicom.c')]]
test_defs += [['formats_render', ['unit', 'image'], files('test_formats_render.c')]]
test_defs += [['tf_paraview', ['unit'], files('test_tf_paraview.c')]]
test_defs += [['eco-cli', ['unit'], files('test_eco_cli.c')]]
# The public headers from C++, linked against the shared library.
if add_languages('cpp', required: false, native: false)
  test('header_cxx', executable('header_cxx', 'header_cxx.cpp',
      dependencies: rayfront_public_dep, override_options: ['cpp_std=c++11'],
      cpp_args: ['-pedantic']), suite: ['unit', 'headers'])
endif
# docs/example/example.c built here, installed + pkg-config, and as a subproject.
example_exe = executable('example', '../docs/example/example.c',
  dependencies: rayfront_public_dep)
packaging_sh = find_program('packaging.sh')
src_root = meson.project_source_root()
build_root = meson.project_build_root()
test('example', packaging_sh, args: [src_root, build_root, 'intree', example_exe],
  suite: ['unit', 'packaging'])
test('packaging_install', packaging_sh, args: [src_root, build_root, 'install'],
  suite: 'packaging', timeout: 300)
test('packaging_subproject', packaging_sh, args: [src_root, build_root, 'subproject'],
  suite: 'packaging', timeout: 900)

# --- tf, image, stats, rf-render CLI ---
test_defs += [['tf', ['unit'], files('test_tf.c')]]
test_defs += [['image', ['unit'], files('test_image.c')]]
test_defs += [['png_memory', ['unit'], files('test_png_memory.c')]]
test_defs += [['stats', ['unit'], files('test_stats.c')]]
test_defs += [['args', ['unit'], files('test_args.c', '../tools/args.c')]]
# End to end through the built rf-render (RF_TOOLS_DIR); needs the engine.
test_defs += [['rf-render-cli', ['unit'], files('test_cli.c')]]
test_defs += [['outputs', ['unit'], files('test_outputs.c'), 300]]

# --- disk provider ---
test_defs += [
  ['disk_store', ['unit'], files('test_disk_store.c')],
  ['disk_corrupt', ['unit'], files('test_disk_corrupt.c')],
  ['disk_kill', ['unit'], files('test_disk_kill.c')],
  ['disk_provider', ['unit'], files('test_disk_provider.c')],
  ['disk_image', ['image'], files('test_disk_image.c')],
  ['disk_cli', ['unit'], files('test_disk_cli.c')],
  ['levels', ['unit', 'image'], files('test_levels.c'), 300],
  ['store_bytes', ['unit'], files('test_store_bytes.c')],
]

# --- reliability: fault injection through the rf__sys seam ---
test_defs += [['faults_output', ['unit'], files('test_faults_output.c')]]
test_defs += [['faults_provider', ['unit'], files('test_faults_provider.c'), 300]]

# --- provider conformance: the same cases against every back-end ---
test_defs += [['conformance', ['unit'], files('test_conformance.c')]]

# --- light and shadows ---
test_defs += [['shadows', ['image'], files('test_shadows.c'), 300]]
test_defs += [['light_grid', ['unit'], files('test_light_grid.c')]]

# --- end of sections ---

foreach t : test_defs
  exe = executable('test_' + t[0], t[2],
    include_directories: inc, dependencies: [rayfront_dep, cmocka_dep])
  test(t[0], exe, suite: t[1], env: test_env, timeout: t.length() > 3 ? t[3] : 120)
endforeach

# --- rf-bench ---
# rf-bench fig7 on a tiny configuration: CSV header, counter identity, rayfront never
# refetches and fetches fewer cells than every baseline at the smallest cache.
python3 = find_program('python3', required: false)
if python3.found()
  test('rf-bench-fig7', python3,
    args: [files('check_rf_bench.py'), rf_bench, rf_render, rf_gen,
           meson.current_build_dir() / 'rf-bench-fig7'],
    suite: ['unit'], timeout: 300)
endif
# Shadowed renders from a brick store (--provider=disk, C = 1 and 3) write shm's PNGs
# byte for byte, both sweeps thrashless (tests/shadows_cli.py; mpi below).
if python3.found()
  test('shadows_cli_disk', python3,
    args: [files('shadows_cli.py'), 'disk', rf_render, rf_gen, rf_brick],
    depends: [rf_render, rf_gen, rf_brick], suite: ['image'], timeout: 300)
endif

# --- fuzz targets: their corpora as regression tests (tests/fuzz) ---
subdir('fuzz')

# --- rf-view: the HTTP API and the page in a browser (Debian's python3 for selenium) ---
if is_variable('rf_view') and microhttpd_dep.found()
  sys_python3 = find_program('/usr/bin/python3', 'python3', required: false)
  if sys_python3.found()
    foreach c : [['bytes', 120], ['errors', 120], ['cancel', 180], ['stress', 300], ['levels', 180]]
      test('viewer_' + c[0], sys_python3,
        args: [files('viewer_http.py'), c[0], rf_view.full_path(), rf_render.full_path(), rf_gen.full_path(),
               meson.current_build_dir() / 'viewer-scratch'],
        depends: [rf_view, rf_render, rf_gen], suite: ['unit', 'viewer'], timeout: c[1])
    endforeach
    # Headless Chromium through Debian's chromedriver; skipped (77) without it.
    test('viewer_browser', sys_python3,
      args: [files('viewer_browser.py'), rf_view.full_path(), rf_render.full_path(),
             rf_gen.full_path(), meson.current_build_dir() / 'viewer-scratch'],
      depends: [rf_view, rf_render, rf_gen], suite: ['unit', 'viewer', 'browser'], timeout: 240,
      is_parallel: false)
  endif
endif

# --- mpi tests (under mpirun) ---
# Each MPI test runs under mpirun for every listed rank count, in the 'mpi'
# suite, one at a time (is_parallel: false): they oversubscribe the cores.
if mpi_dep.found()
  # The installed header on its own, as C and (if there is a C++ compiler) C++.
  mpi_hdr_inc = include_directories('../include', '../transports/mpi')
  test('header_rf_mpi', executable('header_rf_mpi', 'header_mpi.c',
      include_directories: mpi_hdr_inc, link_with: [librayfront.get_shared_lib(), librayfront_mpi_shared],
      dependencies: mpi_dep), suite: ['unit', 'headers', 'mpi'])
  if add_languages('cpp', required: false, native: false)
    # (MPI's own deprecated C++ bindings are left out: they do not compile warning-free.)
    mpi_hdr_cpp = configure_file(input: 'header_mpi.c', output: 'header_mpi.cpp', copy: true)
    test('header_rf_mpi_cxx', executable('header_rf_mpi_cxx', mpi_hdr_cpp,
        include_directories: mpi_hdr_inc, link_with: [librayfront.get_shared_lib(), librayfront_mpi_shared],
        dependencies: mpi_dep, override_options: ['cpp_std=c++11'],
        cpp_args: ['-pedantic', '-DOMPI_SKIP_MPICXX', '-DMPICH_SKIP_MPICXX']),
      suite: ['unit', 'headers', 'mpi'])
  endif
  mpirun = find_program('mpirun', 'mpiexec', required: false)
  if mpirun.found()
    mpi_env = environment()
    mpi_env.set('OMPI_ALLOW_RUN_AS_ROOT', '1')
    mpi_env.set('OMPI_ALLOW_RUN_AS_ROOT_CONFIRM', '1')
    mpi_env.set('OMPI_MCA_rmaps_base_oversubscribe', '1')
    mpi_env.set('RF_TOOLS_DIR', meson.project_build_root() / 'tools')
    mpi_fetch_exe = executable('test_mpi_fetch', 'test_mpi_fetch.c',
      include_directories: inc, dependencies: [rayfront_mpi_dep])
    mpi_render_exe = executable('test_mpi_render', 'test_mpi_render.c',
      include_directories: inc, dependencies: [rayfront_mpi_dep])
    mpi_store_exe = executable('test_mpi_store', 'test_mpi_store.c',
      include_directories: inc, dependencies: [rayfront_mpi_dep])
    mpi_shadows_exe = executable('test_mpi_shadows', 'test_mpi_shadows.c',
      include_directories: inc, dependencies: [rayfront_mpi_dep])
    foreach np : ['1', '2', '3']
      test('mpi_shadows_np' + np, mpirun,
        args: ['--oversubscribe', '-np', np, mpi_shadows_exe],
        env: mpi_env, suite: 'mpi', timeout: 300, is_parallel: false)
    endforeach
    mpi_conformance_exe = executable('test_mpi_conformance', 'test_conformance.c',
      include_directories: inc, dependencies: [rayfront_mpi_dep],
      c_args: ['-DRFT_CONFORMANCE_MPI'])
    foreach np : ['1', '2', '3']
      test('mpi_conformance_np' + np, mpirun,
        args: ['--oversubscribe', '-np', np, mpi_conformance_exe],
        env: mpi_env, suite: 'mpi', timeout: 120, is_parallel: false)
    endforeach
    foreach np : ['1', '2', '3', '4']
      test('mpi_store_np' + np, mpirun,
        args: ['--oversubscribe', '-np', np, mpi_store_exe],
        env: mpi_env, suite: 'mpi', timeout: 120, is_parallel: false)
      test('mpi_fetch_np' + np, mpirun,
        args: ['--oversubscribe', '-np', np, mpi_fetch_exe],
        env: mpi_env, suite: 'mpi', timeout: 120, is_parallel: false)
      test('mpi_render_np' + np, mpirun,
        args: ['--oversubscribe', '-np', np, mpi_render_exe],
        env: mpi_env, suite: 'mpi', timeout: 300, is_parallel: false)
    endforeach
    # rf-render --provider=mpi end to end (tests/mpi_cli.py).
    python3 = find_program('python3', required: false)
    if python3.found()
      mpi_cli = files('mpi_cli.py')
      cli = [mpirun.full_path(), rf_render.full_path(), rf_gen.full_path()]
      foreach np : ['1', '2', '3', '4']
        test('mpi_cli_images_np' + np, python3, args: [mpi_cli[0], 'images'] + cli + [np],
          depends: [rf_render, rf_gen], env: mpi_env, suite: 'mpi', timeout: 300,
          is_parallel: false)
      endforeach
      test('mpi_cli_tiny_cache', python3, args: [mpi_cli[0], 'tiny-cache'] + cli,
        depends: [rf_render, rf_gen], env: mpi_env, suite: 'mpi', timeout: 300,
        is_parallel: false)
      test('mpi_cli_disagree', python3, args: [mpi_cli[0], 'disagree'] + cli,
        depends: [rf_render, rf_gen], env: mpi_env, suite: 'mpi', timeout: 300,
        is_parallel: false)
      test('mpi_cli_bad_input', python3,
        args: [mpi_cli[0], 'bad-input'] + cli + [rf_brick.full_path()],
        depends: [rf_render, rf_gen, rf_brick], env: mpi_env, suite: 'mpi', timeout: 300,
        is_parallel: false)
      # Shadowed renders under mpirun: shm's PNGs and counts, both sweeps thrashless.
      foreach np : ['2', '3']
        test('shadows_cli_mpi_np' + np, python3,
          args: [files('shadows_cli.py')[0], 'mpi'] + cli + [np],
          depends: [rf_render, rf_gen], env: mpi_env, suite: 'mpi', timeout: 300,
          is_parallel: false)
      endforeach
      # Figures, not a test: meson test --benchmark --suite mpi
      benchmark('mpi_bench', python3,
        args: [files('../bench/mpi_bench.py')[0], '--tools', meson.project_build_root() / 'tools',
          '--mpirun', mpirun.full_path()],
        depends: [rf_render, rf_gen], env: mpi_env, suite: 'mpi', timeout: 1800)
    endif
  endif
endif

# --- reliability under MPI: a stopped or killed rank ends the job ---
if mpi_dep.found() and find_program('mpirun', 'mpiexec', required: false).found()
  mpi_peer_exe = executable('test_mpi_peer', 'test_mpi_peer.c',
    include_directories: inc, dependencies: [rayfront_mpi_dep])
  mpi_peer_env = environment()
  mpi_peer_env.set('OMPI_ALLOW_RUN_AS_ROOT', '1')
  mpi_peer_env.set('OMPI_ALLOW_RUN_AS_ROOT_CONFIRM', '1')
  foreach mode : ['stop', 'kill']
    foreach np : ['2', '3']
      test('mpi_peer_' + mode + '_np' + np, find_program('mpi_peer.sh'),
        args: [find_program('mpirun', 'mpiexec').full_path(), mpi_peer_exe, np, mode],
        env: mpi_peer_env, suite: 'mpi', timeout: 120, is_parallel: false)
    endforeach
  endforeach
endif
