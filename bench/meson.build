# Speed benchmarks (docs/BENCHMARKS.md, "Speed"): figures, never pass/fail on a timing.
# `meson test -C BUILD --benchmark` runs them; the full run takes minutes.
rf_speed_bench = executable('rf-speed-bench', 'speed.c',
  include_directories: inc, dependencies: [rayfront_dep])
benchmark('speed', rf_speed_bench, timeout: 1800)
benchmark('speed-quick', rf_speed_bench, args: ['--quick'], timeout: 600)

# The out-of-core benchmark (meson benchmark, not a test).
disk_bench = executable('disk-bench', 'disk-bench.c',
  include_directories: inc, dependencies: [rayfront_dep])
benchmark('disk_1024', find_program('disk_bench.sh'), args: [disk_bench],
  timeout: 3600)

# rf-bench: the paper's experiments (Python 3 + python3-matplotlib). Not
# installed: copied into the build dir (BUILD/bench/rf-bench), from where it
# finds rf-render and rf-gen in BUILD/tools (tests/meson.build's rf-bench-fig7
# runs this copy).
rf_bench = configure_file(input: 'rf-bench', output: 'rf-bench', copy: true)

# The C side of the Python binding's per-call overhead (bench/call_overhead.py
# runs it interleaved with rayfront.Renderer.render; docs/python.md).
call_overhead_bench = executable('call-overhead-bench', 'call-overhead.c',
  include_directories: inc, dependencies: [rayfront_dep])
