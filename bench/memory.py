#!/usr/bin/env python3
"""Peak memory of a render: rf-render's resident set against the volume's size and VTK's.

Cases (every render 256x256, 2 workers, one frame, the default view):
  spheres 512^3 uint8 (rf-gen spheres), rf-render --provider=shm --tf=spheres;
  noise 256^3 uint8 (uniform random bytes, seed 1, written here as a raw
  NRRD: nothing is empty, nothing skipped), rf-render --provider=shm
  --tf=ramp:0.1,0.9,1 --range=0,255;
  spheres 1024^3 uint8 as a brick store (rf-gen spheres -o X.rfb, streamed),
  rf-render --provider=disk --cache=256 --workers=2: the out-of-core path.

RayFront's figure is the peak resident set (ru_maxrss from wait4) of the
rf-render process. VTK's is that of a child Python that imports vtk and
numpy, reads the same NRRD into a numpy array (np.fromfile, shared with the
vtkImageData, not copied), and renders the same view and transfer function
with vtkFixedPointVolumeRayCastMapper (bench/vtk_compare.py's scene, 2
threads); its import baseline (peak RSS right after `import vtk, numpy`, in
the same child) is subtracted, so the figure is what the volume and the
render add. The 1024^3 store has no VTK figure (VTK would hold it whole).

The table: volume, raw MiB (voxels x bytes), RayFront peak RSS MiB, its ratio
to raw, VTK's peak RSS less baseline (and the baseline). `--shading` renders
both shaded (VTK then keeps gradient tables too).

  python3 bench/memory.py --build=BUILD [--vtk-python=/tmp/venv-vtk/bin/python]
      [--work=/tmp/rf-memory] [--shading] [--skip-disk] [--skip-vtk]

Not part of meson test. Needs about 1.2 GiB free in --work for the 1024^3
store and the 512^3 volume (checked first).
"""
import argparse
import json
import os
import random
import shutil
import subprocess
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
MIB = 1024.0 * 1024.0


def machine():
    up = subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip()
    model = "?"
    for line in open("/proc/cpuinfo"):
        if line.startswith("model name"):
            model = line.split(":", 1)[1].strip()
            break
    mem = "?"
    for line in open("/proc/meminfo"):
        if line.startswith("MemTotal"):
            mem = "%.1f GiB" % (int(line.split()[1]) / MIB)
            break
    return "uptime: %s\ncpu: %s, %d cores, %s RAM" % (up, model, os.cpu_count() or 0, mem)


def run_measured(cmd, capture=False):
    """(peak RSS MiB, wall s, stdout text) of one child, which must succeed."""
    t0 = time.perf_counter()
    p = subprocess.Popen(cmd, stdout=subprocess.PIPE if capture else subprocess.DEVNULL,
                         stderr=subprocess.PIPE)
    out = p.stdout.read() if capture else b""
    err = p.stderr.read()
    _, status, ru = os.wait4(p.pid, 0)
    p.returncode = os.waitstatus_to_exitcode(status)
    wall = time.perf_counter() - t0
    if p.returncode != 0:
        sys.exit("memory.py: failed (%d): %s\n%s" % (p.returncode, " ".join(cmd),
                                                   err.decode(errors="replace")))
    return ru.ru_maxrss / 1024.0, wall, out.decode()


def write_noise(path, n, seed=1):
    """A raw uint8 NRRD of n^3 uniform random bytes, written slab by slab."""
    rng = random.Random(seed)
    tmp = path + ".tmp"
    with open(tmp, "wb") as f:
        f.write(b"NRRD0004\ntype: uint8\ndimension: 3\nsizes: %d %d %d\nencoding: raw\n\n" %
                (n, n, n))
        for _ in range(n):
            f.write(rng.randbytes(n * n))
    os.replace(tmp, path)


def vtk_child(volume, spec, shading, image, workers):
    """In the child: import, baseline, read, render once; print the two peaks (KiB)."""
    import resource
    sys.path.insert(0, HERE)
    import numpy as np  # noqa: F401  (part of the baseline)
    import vtk_compare as vc  # imports vtk
    base = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    with open(volume, "rb") as f:
        head = f.read(4096)
    end = head.index(b"\n\n") + 2
    fields = dict(l.split(": ", 1) for l in head[:end].decode().splitlines()[1:] if ": " in l)
    dims = [int(x) for x in fields["sizes"].split()]
    arr = np.fromfile(volume, np.uint8, offset=end).reshape(dims[::-1])
    args = argparse.Namespace(step=0.5, image=image, zoom=1.0)
    scene = vc.VtkScene(arr, dims, spec, shading, args, copy=False)
    scene.render_frames(workers, 30.0, 20.0, 1, 1.0)
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    print(json.dumps({"baseline_kib": base, "peak_kib": peak,
                      "vtk": vc.vtk.vtkVersion.GetVTKVersion()}))


def main():
    ap = argparse.ArgumentParser(description="Peak RSS of rf-render (shm, disk) against the "
                                 "volume's raw size and VTK's fixed-point ray caster.")
    ap.add_argument("--build", default="build", help="RayFront build dir (default: build)")
    ap.add_argument("--vtk-python", default="/tmp/venv-vtk/bin/python",
                    help="a Python with vtk and numpy (/tmp/venv-vtk/bin/python)")
    ap.add_argument("--work", default="/tmp/rf-memory", help="volumes, store, frames")
    ap.add_argument("--image", type=int, default=256, help="image edge (256)")
    ap.add_argument("--workers", type=int, default=2, help="workers / VTK threads (2)")
    ap.add_argument("--shading", action="store_true", help="render shaded")
    ap.add_argument("--skip-disk", action="store_true", help="leave out the 1024^3 store")
    ap.add_argument("--skip-vtk", action="store_true", help="leave out VTK")
    ap.add_argument("--vtk-child", nargs=2, metavar=("VOLUME", "TF"), help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.vtk_child:
        vtk_child(args.vtk_child[0], args.vtk_child[1], args.shading, args.image, args.workers)
        return
    tools = os.path.join(args.build, "tools")
    rf_gen, rf_render = os.path.join(tools, "rf-gen"), os.path.join(tools, "rf-render")
    for t in (rf_gen, rf_render):
        if not os.access(t, os.X_OK):
            sys.exit("memory.py: %s: not found; build first" % t)
    os.makedirs(args.work, exist_ok=True)
    need = (0 if args.skip_disk else 300 * MIB) + 160 * MIB
    free = shutil.disk_usage(args.work).free
    if free < need:
        sys.exit("memory.py: %s: %.0f MiB free, want %.0f" % (args.work, free / MIB, need / MIB))
    use_vtk = not args.skip_vtk
    if use_vtk and (not os.access(args.vtk_python, os.X_OK) or
                    subprocess.run([args.vtk_python, "-c", "import vtk, numpy"],
                                   capture_output=True).returncode != 0):
        print("memory.py: %s is not a Python that imports vtk and numpy: VTK left out"
              % args.vtk_python)
        use_vtk = False
    print(machine())
    print("# rf-render: %dx%d, %d workers, one frame, az 30 el 20%s" %
          (args.image, args.image, args.workers, ", --shading" if args.shading else ""),
          flush=True)

    cases = []
    sph = os.path.join(args.work, "spheres-512.nrrd")
    if not os.path.exists(sph):
        subprocess.run([rf_gen, "spheres", "--size=512", "-o", sph], check=True)
    cases.append(("spheres 512^3", sph, "shm", "spheres", [], 512 ** 3))
    noise = os.path.join(args.work, "noise-256.nrrd")
    if not os.path.exists(noise):
        write_noise(noise, 256)
    cases.append(("noise 256^3", noise, "shm", "ramp:0.1,0.9,1", ["--range=0,255"], 256 ** 3))
    if not args.skip_disk:
        store = os.path.join(args.work, "spheres-1024.rfb")
        if not os.path.exists(store):
            t0 = time.perf_counter()
            subprocess.run([rf_gen, "spheres", "--size=1024", "-o", store], check=True)
            print("# built %s in %.0f s (%.0f MiB)" % (store, time.perf_counter() - t0,
                                                      os.path.getsize(store) / MIB), flush=True)
        cases.append(("spheres 1024^3 .rfb", store, "disk", "spheres",
                      ["--cache=256", "--io-threads=2"], 1024 ** 3))

    rows = []
    for name, vol, prov, spec, extra, voxels in cases:
        stats = os.path.join(args.work, "stats.json")
        cmd = [rf_render, "--provider=" + prov, "--volume=" + vol, "--tf=" + spec,
               "--size=%d" % args.image, "--workers=%d" % args.workers, "--quiet",
               "--output=" + os.path.join(args.work, "frame.png"), "--stats=" + stats] + extra
        if args.shading:
            cmd.append("--shading")
        rss, wall, _ = run_measured(cmd)
        with open(stats) as f:
            st = json.load(f)
        vtk_rss = vtk_base = None
        if use_vtk and prov == "shm":
            vcmd = [args.vtk_python, os.path.abspath(__file__), "--vtk-child", vol, spec,
                    "--image=%d" % args.image, "--workers=%d" % args.workers]
            if args.shading:
                vcmd.append("--shading")
            _, _, out = run_measured(vcmd, capture=True)
            j = json.loads(out.strip().splitlines()[-1])
            vtk_base = j["baseline_kib"] / 1024.0
            vtk_rss = (j["peak_kib"] - j["baseline_kib"]) / 1024.0
        raw = voxels / MIB
        rows.append((name, prov, raw, rss, rss / raw, vtk_rss, vtk_base,
                     st["peak_cache_bytes"] / MIB, wall))
        print("%s (%s): peak RSS %.0f MiB in %.1f s" % (name, prov, rss, wall), flush=True)

    print("\n%-20s %-5s %8s %12s %9s %14s %13s %11s" % (
        "volume", "prov", "raw MiB", "RayFront MiB", "/ raw", "VTK MiB (-base)", "VTK base MiB",
        "cache MiB"))
    for name, prov, raw, rss, ratio, vtk_rss, vtk_base, cache, _ in rows:
        print("%-20s %-5s %8.0f %12.0f %8.2fx %14s %13s %11.1f" % (
            name, prov, raw, rss, ratio, "-" if vtk_rss is None else "%.0f" % vtk_rss,
            "-" if vtk_base is None else "%.0f" % vtk_base, cache))
    print("(RayFront: peak RSS of rf-render; cache: the stats' peak_cache_bytes, all workers)")
    print(machine())


if __name__ == "__main__":
    main()
