project('rayfront', 'c',
  version: '0.2.0',
  license: 'MIT',
  meson_version: '>= 1.0.0',
  default_options: ['c_std=c11', 'warning_level=2', 'buildtype=release', 'b_ndebug=if-release'])

cc = meson.get_compiler('c')
# Bit-identical images across code paths need the same floating-point
# operations everywhere: no contraction into FMA, no fast-math.
add_project_arguments(cc.get_supported_arguments([
    '-ffp-contract=off', '-fno-fast-math', '-D_POSIX_C_SOURCE=200809L', '-D_DEFAULT_SOURCE']),
  language: 'c')

# libFuzzer: every object gets coverage instrumentation; the targets in
# tests/fuzz link the fuzzer's main. Sanitizers come from -Db_sanitize.
if get_option('fuzz')
  if cc.get_id() != 'clang'
    error('-Dfuzz=true needs clang (CC=clang meson setup ...): libFuzzer is part of clang')
  endif
  add_project_arguments('-fsanitize=fuzzer-no-link', language: 'c')
endif

m_dep = cc.find_library('m', required: false)
threads_dep = dependency('threads')
zstd_dep = dependency('libzstd')
png_dep = dependency('libpng')
zlib_dep = dependency('zlib')
jansson_dep = dependency('jansson')
mpi_dep = dependency('mpi', language: 'c', required: get_option('mpi'))
cmocka_dep = dependency('cmocka', required: get_option('tests'))
# Optional readers: each is in when its library is found (docs/formats.md);
# without it the reader refuses its files in one line.
tiff_dep = dependency('libtiff-4', required: get_option('tiff'))
hdf5_dep = dependency('hdf5', language: 'c', required: get_option('hdf5'))
blosc_dep = dependency('blosc', required: get_option('blosc'))
# GDCM ships no pkg-config file: its libraries and headers are looked up
# directly, and the shim (src/readers/dicom_gdcm.cpp) needs a C++ compiler.
dicom_dep = dependency('', required: false)
gdcm_cxx_ok = false
if not get_option('dicom').disabled() and add_languages('cpp', required: get_option('dicom'), native: false)
  cxx = meson.get_compiler('cpp')
  gdcm_cxx_ok = true
  if get_option('fuzz') and cxx.get_id() != 'clang'
    # The fuzz targets would link with this C++ compiler: it must be clang too.
    warning('-Dfuzz=true with a C++ compiler other than clang: no DICOM reader (set CXX=clang++)')
    gdcm_cxx_ok = false
  elif get_option('fuzz')
    add_project_arguments('-fsanitize=fuzzer-no-link', language: 'cpp')
  endif
endif
if gdcm_cxx_ok
  gdcm_inc = '/usr/include/gdcm-3.0'
  gdcm_libs = []
  foreach l : ['gdcmMSFF', 'gdcmDSED', 'gdcmCommon', 'gdcmDICT', 'gdcmIOD']
    gdcm_libs += cxx.find_library(l, required: get_option('dicom'))
  endforeach
  gdcm_ok = cxx.has_header('gdcmImageReader.h', args: ['-I' + gdcm_inc], required: get_option('dicom'))
  foreach l : gdcm_libs
    gdcm_ok = gdcm_ok and l.found()
  endforeach
  if gdcm_ok
    dicom_dep = declare_dependency(dependencies: gdcm_libs, compile_args: ['-isystem', gdcm_inc])
  endif
endif
reader_deps = []
foreach r : [[tiff_dep, 'RF_HAVE_TIFF'], [hdf5_dep, 'RF_HAVE_HDF5'], [blosc_dep, 'RF_HAVE_BLOSC']]
  if r[0].found()
    add_project_arguments('-D' + r[1] + '=1', language: ['c', 'cpp'])
    reader_deps += r[0]
  endif
endforeach
# DICOM: the GDCM shim is a module of its own, librayfront-dicom.so, that
# src/readers/dicom.c loads on the first DICOM directory (GDCM builds its
# dictionaries when its libraries load: about 11 MB and the start-up time
# of every process that links it). It is looked for beside the object the
# reader is linked into and in its rayfront/ subdirectory, then in this
# build tree, then where it is installed.
dicom_module_name = 'librayfront-dicom.so'
dicom_module_dir = get_option('libdir') / 'rayfront'
if not get_option('library') and get_option('python').allowed()
  dicom_module_dir = import('python').find_installation(pure: false).get_install_dir() / 'rayfront'
endif
if dicom_dep.found()
  add_project_arguments('-DRF_HAVE_DICOM=1', language: ['c', 'cpp'])
  add_project_arguments(
    '-DRF_DICOM_MODULE_BUILD="' + meson.project_build_root() / dicom_module_name + '"',
    '-DRF_DICOM_MODULE_INSTALL="' + get_option('prefix') / dicom_module_dir / dicom_module_name + '"',
    language: 'c')
  reader_deps += dependency('dl')
endif

inc = include_directories('include', 'src', 'transports')

rf_src = []
rf_deps = [m_dep, threads_dep, zstd_dep, png_dep, zlib_dep, jansson_dep] + reader_deps
subdir('include')
subdir('src')
subdir('transports')

# -Dlibrary=false (the Python package's build): no shared library, nothing
# installed, one static PIC archive that the extension module links in.
if get_option('library')
  librayfront = both_libraries('rayfront', rf_src,
    include_directories: inc,
    dependencies: rf_deps,
    c_args: ['-DRF_BUILDING_LIBRARY'],
    gnu_symbol_visibility: 'hidden',
    version: meson.project_version(),
    # The ABI's number: bumped whenever a public struct or the provider table
    # changes other than into reserved space (0.2: the store's rf_store_*
    # names, provider table version 2).
    soversion: '2',
    install: true)
  librayfront_static = librayfront.get_static_lib()
else
  librayfront_static = static_library('rayfront', rf_src,
    include_directories: inc,
    dependencies: rf_deps,
    c_args: ['-DRF_BUILDING_LIBRARY'],
    gnu_symbol_visibility: 'hidden',
    pic: true,
    install: false)
endif
rayfront_dep = declare_dependency(link_with: librayfront_static,
  include_directories: inc, dependencies: rf_deps)

if dicom_dep.found()
  shared_module('rayfront-dicom', 'src/readers/dicom_gdcm.cpp',
    include_directories: inc,
    dependencies: dicom_dep,
    install: get_option('library') or get_option('python').allowed(),
    install_dir: dicom_module_dir)
endif

if get_option('library')
  # Tests link the static library so they can reach rf__ internals.
  rayfront_shared_dep = declare_dependency(link_with: librayfront.get_shared_lib(),
    include_directories: inc, dependencies: rf_deps)

  # What other projects use: the shared library and the public headers only
  # (rayfront/*.h; the providers' rf_shm.h and rf_disk.h, installed beside them,
  # as <rf_shm.h> / <rf_disk.h>). As a Meson
  # subproject: dependency('rayfront', fallback: 'rayfront') finds it (or
  # get_variable('rayfront_public_dep')); rayfront_dep is this tree's own
  # static build with the internals, for the tools and tests.
  rayfront_public_dep = declare_dependency(link_with: librayfront.get_shared_lib(),
    include_directories: include_directories('include', 'transports/shm', 'transports/disk'))
  meson.override_dependency('rayfront', rayfront_public_dep)

  pkg = import('pkgconfig')
  # subdirs: <rayfront/rayfront.h> and <rf_shm.h> both resolve, as with the
  # subproject's dependency.
  pkg.generate(librayfront.get_shared_lib(), name: 'rayfront',
    description: 'Parallel out-of-core volume ray casting with an advancing ray-front',
    subdirs: ['.', 'rayfront'])
endif

# librayfront-mpi, over the core (transports/mpi/meson.build).
rayfront_mpi_dep = disabler()
if mpi_dep.found()
  if not get_option('library')
    error('the mpi provider needs -Dlibrary=true (or -Dmpi=disabled)')
  endif
  subdir('transports/mpi')
endif

if get_option('tools')
  subdir('tools')
  subdir('bench')
endif
tests_on = get_option('tests') and cmocka_dep.found()
if tests_on and not (get_option('tools') and get_option('library'))
  error('the tests need -Dtools=true and -Dlibrary=true (or -Dtests=false)')
endif
if tests_on
  subdir('tests')
elif get_option('fuzz')
  subdir('tests/fuzz')
endif

# The Python package (python/meson.build): pyproject.toml turns it on.
py = import('python').find_installation(pure: false, required: get_option('python'))
if py.found() and not get_option('python').disabled()
  subdir('python')
endif

summary({
  'TIFF (libtiff)': tiff_dep.found(),
  'HDF5 (libhdf5)': hdf5_dep.found(),
  'Zarr, OME-Zarr (jansson, zlib, zstd)': true,
  'Zarr blosc codec (libblosc)': blosc_dep.found(),
  'DICOM series (GDCM)': dicom_dep.found(),
}, section: 'Readers')
summary({
  'librayfront-mpi (mpi provider)': mpi_dep.found(),
  'library (shared, installed)': get_option('library'),
  'tools': get_option('tools'),
  'tests': tests_on,
  'python package': py.found() and not get_option('python').disabled(),
  'slow tests': get_option('slow_tests'),
  'fuzz targets': get_option('fuzz'),
  'rf-view (web viewer, libmicrohttpd)': get_option('tools') and microhttpd_dep.found(),
}, section: 'RayFront')
