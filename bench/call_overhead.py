#!/usr/bin/env python3
"""The Python binding's per-call overhead over the C render.

    python bench/call_overhead.py BUILD/bench/call-overhead-bench [--renders=400]

Both sides render the same thing: the head phantom (128^3, shm, two workers),
the "head" preset, shaded, 256^2, each frame turned by one degree, the volume
cut into cells once per side. Single renders alternate: one in C
(rf_renderer_render in call-overhead-bench, a resident process that renders
one frame per line it is sent and times it itself), one through
rayfront.Renderer.render (timed around the call: keyword checks, the GIL
released, the helper thread, the RGBA8 conversion, the numpy array), the
order swapped every pair, after ten untimed warm-ups each. Prints the medians
of wall time and of process CPU time (all threads: robust on a shared
machine), the median of the pairs' ratios, and the machine's load and CPU.
"""

import argparse
import os
import statistics
import subprocess
import time

import rayfront


def cpu_name():
    with open("/proc/cpuinfo") as f:
        for line in f:
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    return "unknown"


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("bench")
    ap.add_argument("--renders", type=int, default=400)
    ap.add_argument("--size", type=int, default=256)
    ap.add_argument("--workers", type=int, default=2)
    a = ap.parse_args()

    head = rayfront.dataset("head", 128)
    r = rayfront.Renderer(head, tf="head", shading=True, workers=a.workers, size=a.size)
    c = subprocess.Popen([a.bench, str(a.size), str(a.workers)], stdin=subprocess.PIPE,
                         stdout=subprocess.PIPE, text=True, bufsize=1)

    def c_once(az):
        c.stdin.write(f"{az}\n")
        c.stdin.flush()
        return tuple(map(float, c.stdout.readline().split()))

    def py_once(az):
        c0, t0 = time.process_time(), time.perf_counter()
        r.render(azimuth=az)
        return time.perf_counter() - t0, time.process_time() - c0

    for i in range(10):
        c_once(30 + i)
        py_once(30 + i)
    c_render, c_convert, c_cpu, py, py_cpu = [], [], [], [], []
    for i in range(a.renders):
        az = 30 + i % 360
        if i % 2:
            p, pc = py_once(az)
            x, y, z = c_once(az)
        else:
            x, y, z = c_once(az)
            p, pc = py_once(az)
        c_render.append(x)
        c_convert.append(y)
        c_cpu.append(z)
        py.append(p)
        py_cpu.append(pc)
    c.stdin.close()
    c.wait()
    med = statistics.median
    mc, mcc, mp, cc, pc = map(med, (c_render, c_convert, py, c_cpu, py_cpu))
    ratio = med(p / c for p, c in zip(py, c_render))
    cpu_ratio = med(p / c for p, c in zip(py_cpu, c_cpu))
    print(f"renders: {len(py)} per side, {a.size}x{a.size}, head 128^3 shaded, {a.workers} workers")
    print(f"C rf_renderer_render:          wall {mc * 1e3:8.3f} ms   cpu {cc * 1e3:8.3f} ms")
    print(f"C render + rf_rgba_to_rgba8:   wall {mcc * 1e3:8.3f} ms")
    print(f"Python Renderer.render:        wall {mp * 1e3:8.3f} ms   cpu {pc * 1e3:8.3f} ms")
    print(f"overhead, medians:             wall {(mp / mc - 1) * 100:+6.2f} %      cpu {(pc / cc - 1) * 100:+6.2f} %")
    print(f"overhead, median pair ratio:   wall {(ratio - 1) * 100:+6.2f} %      cpu {(cpu_ratio - 1) * 100:+6.2f} %")
    print(f"uptime: {subprocess.run(['uptime'], capture_output=True, text=True).stdout.strip()}")
    print(f"cpu: {cpu_name()} ({os.cpu_count()} online)")


if __name__ == "__main__":
    main()
