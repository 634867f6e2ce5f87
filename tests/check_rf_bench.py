"""meson test: run `rf-bench fig7 --quick --tiny --no-plots` and check its CSV.

Usage: check_rf_bench.py RF_BENCH RF_RENDER RF_GEN OUT_DIR
Checks, per provider (counts only, never a timing):
- the header (traversal,cache_cells,wall_s,fetches,refetches,decompressions first, then
  provider, frames, frames_per_phase);
- the counter identity fetches == cells_needed + wasted_fetches + refetches on every row;
- the ray-front never refetches, at any cache size and any frames per sweep;
- at the smallest cache the ray-front, at one frame per sweep and at all frames in one
  sweep, fetches fewer cells than every baseline;
- at every cache the ray-front at one frame per sweep fetches no more than the best
  baseline, and all frames in one sweep no more than one frame per sweep;
- a baseline's fetches do not depend on the frames per sweep (it renders frame by frame
  with one LRU cache: rf-bench runs it once on the full configuration);
- at a cache that holds every cell, one frame per sweep fetches (and on disk decompresses)
  no more than 1.05x all frames in one sweep: the cells outlive the sweeps.
"""
import csv
import os
import shutil
import subprocess
import sys

HEADER = ["traversal", "cache_cells", "wall_s", "fetches", "refetches", "decompressions",
          "provider", "frames", "frames_per_phase"]
BASELINES = ("scanline", "spiral", "hilbert")
INTS = ("cache_cells", "fetches", "refetches", "decompressions", "cells_needed",
        "wasted_fetches", "frames", "frames_per_phase", "cells_total")


def fail(msg):
    print("FAIL: " + msg)
    sys.exit(1)


def main(bench, render, gen, out):
    shutil.rmtree(out, ignore_errors=True)
    cmd = [sys.executable, bench, "fig7", "--quick", "--tiny", "--no-plots", "--no-mpi",
           "--out=" + out, "--rf-render=" + render, "--rf-gen=" + gen]
    print(" ".join(cmd), flush=True)
    p = subprocess.run(cmd)
    if p.returncode != 0:
        fail("rf-bench exited %d" % p.returncode)
    with open(os.path.join(out, "fig7.csv"), newline="") as f:
        rd = csv.reader(f)
        header = next(rd)
        rows = [dict(zip(header, r)) for r in rd]
    if header[:len(HEADER)] != HEADER:
        fail("header %s does not start with %s" % (header, HEADER))
    if not rows:
        fail("no rows")
    for r in rows:
        for k in INTS:
            r[k] = int(r[k])
        if r["fetches"] != r["cells_needed"] + r["wasted_fetches"] + r["refetches"]:
            fail("fetches != needed + wasted + refetches in %s" % r)
        if r["traversal"] == "rayfront" and r["refetches"] != 0:
            fail("rayfront refetched at cache %d, %d frames/sweep"
                 % (r["cache_cells"], r["frames_per_phase"]))
    for prov in sorted({r["provider"] for r in rows}):
        d = [r for r in rows if r["provider"] == prov]
        nf = d[0]["frames"]
        if nf < 2:
            fail("%s: %d frame(s): fig7 must render several" % (prov, nf))
        caches = sorted({r["cache_cells"] for r in d})
        at = {(r["traversal"], r["cache_cells"], r["frames_per_phase"]): r for r in d}
        for cc in caches:
            for t in BASELINES + ("rayfront",):
                for k in (1, nf):
                    if (t, cc, k) not in at:
                        fail("%s: no %s row at cache %d, %d frames/sweep" % (prov, t, cc, k))
            f = {key: at[key]["fetches"] for key in at if key[1] == cc}
            rf1, rfn = f[("rayfront", cc, 1)], f[("rayfront", cc, nf)]
            for t in BASELINES:
                if f[(t, cc, 1)] != f[(t, cc, nf)]:
                    fail("%s cache %d: %s fetched %d at 1 frame/sweep, %d at %d" % (
                        prov, cc, t, f[(t, cc, 1)], f[(t, cc, nf)], nf))
                if rf1 > f[(t, cc, 1)]:
                    fail("%s cache %d: rayfront fetched %d at 1 frame/sweep, more than %s's %d"
                         % (prov, cc, rf1, t, f[(t, cc, 1)]))
                if cc == caches[0] and not (rf1 < f[(t, cc, 1)] and rfn < f[(t, cc, 1)]):
                    fail("%s cache %d: rayfront fetched %d / %d, not fewer than %s's %d"
                         % (prov, cc, rf1, rfn, t, f[(t, cc, 1)]))
            if rfn > rf1:
                fail("%s cache %d: rayfront fetched %d at %d frames/sweep, more than %d at 1"
                     % (prov, cc, rfn, nf, rf1))
            if cc >= d[0]["cells_total"]:
                for key in ("fetches", "decompressions"):
                    one, all_ = at[("rayfront", cc, 1)][key], at[("rayfront", cc, nf)][key]
                    if one > 1.05 * all_:
                        fail("%s cache %d: rayfront %s %d at 1 frame/sweep > 1.05 x %d at %d"
                             % (prov, cc, key, one, all_, nf))
        lo = caches[0]
        print("ok %s: cache %d: fetches %s" % (prov, lo, {
            "%s/%d" % (t, k): at[(t, lo, k)]["fetches"] for t in BASELINES + ("rayfront",)
            for k in (1, nf)}))


if __name__ == "__main__":
    if len(sys.argv) != 5:
        print(__doc__)
        sys.exit(2)
    main(*sys.argv[1:])
