# The Python package (-Dpython=enabled; pyproject.toml sets it with the
# tools, tests, MPI and fuzzing off and -Dlibrary=false): the extension
# module rayfront._rayfront, librayfront linked in statically and its
# symbols kept inside, built against the limited API of Python 3.11 (one
# abi3 module for every later CPython), and the pure-Python package.
py_ext_kw = {}
if meson.version().version_compare('>= 1.3.0')
  py_ext_kw += {'limited_api': '3.11'}
endif
# Older Meson (Debian 12's 1.0) cannot name the module .abi3.so; the source
# sets Py_LIMITED_API itself, so the module is limited-API all the same.
py.extension_module('_rayfront', 'src/_rayfront.c',
  dependencies: [rayfront_dep, threads_dep],
  link_args: cc.get_supported_link_arguments('-Wl,--exclude-libs,ALL'),
  install: true,
  subdir: 'rayfront',
  kwargs: py_ext_kw)
py.install_sources(
  'rayfront/__init__.py', 'rayfront/__init__.pyi', 'rayfront/_rayfront.pyi',
  'rayfront/py.typed',
  subdir: 'rayfront')
