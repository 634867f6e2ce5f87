#!/usr/bin/env python3
"""rf-render --provider=mpi end to end, under mpirun (the mpi suite).

  mpi_cli.py images MPIRUN RF_RENDER RF_GEN NP
      rf-render with NP ranks writes PNG frames byte-identical to
      --provider=shm --workers=NP, and per_worker cells_needed, fetches,
      wasted and refetches equal shm's, for a parallel multi-frame phase,
      a perspective view and a phase change, and with mpi reading a brick
      store (.rfb) of the same volume; refetches are 0 (ray-front); and the
      --wave partial images are byte-identical too.
  mpi_cli.py tiny-cache MPIRUN RF_RENDER RF_GEN
      C = 1 with 4 ranks (more ranks than cores) completes, parallel and
      perspective, several frames per phase.
  mpi_cli.py bad-input MPIRUN RF_RENDER RF_GEN [RF_BRICK]
      a missing file, a truncated or corrupt input, a FIFO, an unwritable output:
      every rank ends, exit status non-zero, exactly one 'rf-render:' line,
      no output file left behind; never a hang (each run has a timeout).
  mpi_cli.py disagree MPIRUN RF_RENDER RF_GEN
      ranks that differ (another file of the same size under the same
      name, the same for a store, --seed, --size, --tf, --frames, one rank
      on --provider=shm) are refused at start-up with one line naming the
      first rank that differs from rank 0, every rank exits non-zero, nothing
      is written, nothing hangs; ranks that agree still render.
"""
import json
import os
import subprocess
import sys
import tempfile

TIMEOUT = 120


def run(cmd, expect_ok=True):
    try:
        p = subprocess.run(cmd, capture_output=True, text=True, timeout=TIMEOUT)
    except subprocess.TimeoutExpired:
        sys.exit("HANG (timeout %ds): %s" % (TIMEOUT, " ".join(cmd)))
    if expect_ok and p.returncode != 0:
        sys.exit("failed (%d): %s\n%s%s" % (p.returncode, " ".join(cmd), p.stdout, p.stderr))
    return p


def mpi(mpirun, np, *args):
    return [mpirun, "--oversubscribe", "-np", str(np)] + list(args)


def make_volume(rf_gen, tmp, name="head", size="40,36,30"):
    path = os.path.join(tmp, name + ".nrrd")
    run([rf_gen, name, "--size=" + size, "-o", path])
    return path


CASES = [
    ["--cell=8", "--cache=4", "--frames=3", "--rotate=2", "--stripe=4", "--tf=head",
     "--shading"],
    ["--cell=8", "--cache=2", "--projection=perspective", "--azimuth=200",
     "--elevation=35", "--frames=2", "--stripe=3"],
    ["--cell=6", "--cache=3", "--frames=3", "--rotate=40", "--azimuth=80"],
    # both on activation: mpi waits for each active cell, serving its peers
    ["--cell=8", "--cache=4", "--frames=3", "--rotate=2", "--stripe=4", "--fetch-ahead=never"],
]

COUNTS = ["rays", "samples", "cells_needed", "fetches", "wasted_fetches", "refetches", "phases"]


def render_pair(mpirun, rf_render, vol, tmp, np, extra, tag, mpi_vol=None):
    out = {}
    for prov in ("shm", "mpi"):
        v = mpi_vol if prov == "mpi" and mpi_vol else vol
        common = ["--volume=" + v, "--size=48x40", "--quiet"] + extra
        pat = os.path.join(tmp, "%s-%s-%%02d.png" % (tag, prov))
        stats = os.path.join(tmp, "%s-%s.json" % (tag, prov))
        args = [rf_render, "--provider=" + prov, "--output=" + pat, "--stats=" + stats] + common
        if tag == "c0":
            args.append("--wave=" + os.path.join(tmp, "wave-%s-%%04d.png" % prov))
        if prov == "shm":
            # mpi's fetches are not immediate, so by default it fetches ahead:
            # shm does too when told (its own default is on activation)
            given = any(a.startswith("--fetch-ahead") for a in extra)
            ahead = [] if given else ["--fetch-ahead=always"]
            run(args + ["--workers=%d" % np] + ahead)
        else:
            run(mpi(mpirun, np, *args))
        with open(stats) as f:
            out[prov] = (pat, json.load(f))
    return out


def images(mpirun, rf_render, rf_gen, np):
    np = int(np)
    with tempfile.TemporaryDirectory() as tmp:
        vol = make_volume(rf_gen, tmp)
        store = os.path.join(tmp, "head.rfb")  # the same volume as a brick store
        run([rf_gen, "head", "--size=40,36,30", "--cell=8", "-o", store])
        for i, extra in enumerate(CASES + [CASES[0]]):
            from_store = i == len(CASES)  # last case: mpi reads the .rfb, shm the .nrrd
            out = render_pair(mpirun, rf_render, vol, tmp, np, extra, "c%d" % i,
                              store if from_store else None)
            (spat, sj), (mpat, mj) = out["shm"], out["mpi"]
            assert mj["provider"] == "mpi" and mj["workers"] == np, mj
            for f in range(sj["frames"]):
                a, b = open(spat % f, "rb").read(), open(mpat % f, "rb").read()
                assert a == b, "case %d frame %d: PNGs differ" % (i, f)
            assert len(mj["per_worker"]) == np
            if i == 0:
                waves = sorted(n for n in os.listdir(tmp) if n.startswith("wave-shm-"))
                assert len(waves) > 2, waves
                for n in waves:
                    a = open(os.path.join(tmp, n), "rb").read()
                    b = open(os.path.join(tmp, n.replace("-shm-", "-mpi-")), "rb").read()
                    assert a == b, "wave image %s differs" % n
            for w, (x, y) in enumerate(zip(sj["per_worker"], mj["per_worker"])):
                for k in COUNTS:
                    assert x[k] == y[k], "case %d rank %d %s: shm %s mpi %s" % (i, w, k, x[k], y[k])
                assert y["refetches"] == 0
                if "--fetch-ahead=never" in extra:  # exactly the cells sampled
                    assert y["wasted_fetches"] == 0 and y["fetches"] == y["cells_needed"], y
            fetches = sum(w["fetches"] for w in mj["per_worker"])
            assert mj["messages"] == 2 * fetches, (mj["messages"], fetches)
            if np > 1:
                assert fetches > 0 and mj["bytes_sent"] > 0
            print("case %d%s: %d frames identical, counts equal (%d fetches)" %
                  (i, " (mpi from the .rfb)" if from_store else "", sj["frames"], fetches))


def tiny_cache(mpirun, rf_render, rf_gen):
    with tempfile.TemporaryDirectory() as tmp:
        vol = make_volume(rf_gen, tmp, "spheres", "48")
        for proj in ("parallel", "perspective"):
            stats = os.path.join(tmp, proj + ".json")
            run(mpi(mpirun, 4, rf_render, "--provider=mpi", "--volume=" + vol, "--cell=8",
                    "--cache=1", "--projection=" + proj, "--frames=4", "--rotate=1",
                    "--size=64", "--quiet", "--stats=" + stats,
                    "--output=" + os.path.join(tmp, proj + "-%d.png")))
            with open(stats) as f:
                j = json.load(f)
            assert j["cache_cells"] == 1 and j["refetches"] == 0 and j["fetches"] > 0, j
            cell_bytes = (8 + 2 * 2) ** 3 * 4  # one cell of edge 8 with 2 ghosts, floats
            for w in j["per_worker"]:
                assert 0 < w["peak_cache_bytes"] <= cell_bytes, w  # C = 1: one cell at most
            print("%s: C=1, 4 ranks, %d frames in %d phase(s): %d fetches, no refetch" %
                  (proj, j["frames"], j["phases"], j["fetches"]))


def expect_failure(cmd, want, outputs, start=None):
    p = run(cmd, expect_ok=False)
    lines = [l for l in p.stderr.splitlines() if l.startswith("rf-render:")]
    assert p.returncode != 0, "exit 0 for: %s" % " ".join(cmd)
    assert len(lines) == 1, "want one rf-render line, got %r" % lines
    assert want in lines[0], "want %r in %r" % (want, lines[0])
    assert start is None or lines[0].startswith(start), "want %r to start %r" % (lines[0], start)
    for o in outputs:
        assert not os.path.exists(o), "left behind: " + o
    print("ok: %s" % lines[0])


def bad_input(mpirun, rf_render, rf_gen, rf_brick=None):
    with tempfile.TemporaryDirectory() as tmp:
        vol = make_volume(rf_gen, tmp)
        out = os.path.join(tmp, "never.png")
        base = [rf_render, "--provider=mpi", "--quiet", "--output=" + out]
        missing = os.path.join(tmp, "missing.nrrd")
        # every rank fails alike: no rank number in the line
        expect_failure(mpi(mpirun, 3, *(base + ["--volume=" + missing])), "missing.nrrd", [out],
                       "rf-render: " + missing + ": ")
        trunc = os.path.join(tmp, "trunc.nrrd")
        with open(vol, "rb") as f, open(trunc, "wb") as g:
            g.write(f.read()[: os.path.getsize(vol) // 2])
        expect_failure(mpi(mpirun, 4, *(base + ["--volume=" + trunc])), "trunc.nrrd", [out])
        # A FIFO (a volume or a store) is refused at once on every rank, not waited on.
        for name in ("fifo.nrrd", "fifo.rfb"):
            fifo = os.path.join(tmp, name)
            os.mkfifo(fifo)
            expect_failure(mpi(mpirun, 2, *(base + ["--volume=" + fifo])),
                           "rf-render: %s: not a regular file (a FIFO)" % fifo, [out],
                           "rf-render: %s: not a regular file (a FIFO)" % fifo)
        bad_out = os.path.join(tmp, "no-such-dir", "x.png")
        expect_failure(mpi(mpirun, 2, rf_render, "--provider=mpi", "--quiet",
                           "--volume=" + vol, "--output=" + bad_out), "no-such-dir", [bad_out])
        expect_failure(mpi(mpirun, 3, rf_render, "--provider=mpi", "--quiet", "--volume=" + vol,
                           "--wave=" + os.path.join(tmp, "no-such-dir", "w%d.png")),
                       "--wave", [])
        if rf_brick:
            store = os.path.join(tmp, "head.rfb")
            run([rf_brick, "build", vol, "-o", store, "--cell=8"])
            data = bytearray(open(store, "rb").read())
            data[len(data) // 2] ^= 0xFF
            bad = os.path.join(tmp, "corrupt.rfb")
            open(bad, "wb").write(data)
            # only the corrupt cell's home rank fails: it is named
            expect_failure(mpi(mpirun, 3, *(base + ["--volume=" + bad, "--cell=8"])),
                           "corrupt.rfb", [out], "rf-render: rank ")
            expect_failure(mpi(mpirun, 2, *(base + ["--volume=" + store, "--cell=16"])),
                           "the store's cells are 8 voxels, not 16", [out])


def disagree(mpirun, rf_render, rf_gen):
    agree_tail = ": every rank must run the same rf-render command"
    with tempfile.TemporaryDirectory() as tmp:
        a, b = os.path.join(tmp, "a"), os.path.join(tmp, "b")
        os.mkdir(a), os.mkdir(b)
        # Two different volumes of the same size under the same relative name.
        run([rf_gen, "head", "--size=24", "-o", os.path.join(a, "v.nrrd")])
        run([rf_gen, "spheres", "--size=24", "-o", os.path.join(b, "v.nrrd")])
        assert os.path.getsize(os.path.join(a, "v.nrrd")) == os.path.getsize(os.path.join(b, "v.nrrd"))
        run([rf_gen, "head", "--size=24", "--cell=8", "-o", os.path.join(a, "s.rfb")])
        run([rf_gen, "spheres", "--size=24", "--cell=8", "-o", os.path.join(b, "s.rfb")])
        out = os.path.join(tmp, "o.png")
        base = [rf_render, "--quiet", "--size=16", "--output=" + out]
        mpi_args = base + ["--provider=mpi"]

        def two(first, second, np1=1, np2=1, wdir1=a, wdir2=a):
            return [mpirun, "--oversubscribe", "-np", str(np1), "--wdir", wdir1] + first + \
                [":", "-np", str(np2), "--wdir", wdir2] + second

        for name in ("v.nrrd", "s.rfb"):
            args = mpi_args + ["--volume=" + name]
            expect_failure(two(args, args, 2, 1, a, b),
                           "rf-render: rank 2: %s is not the same volume as on rank 0 (identity " % name,
                           [out], "rf-render: rank 2: %s is not the same volume" % name)
        vol = mpi_args + ["--volume=v.nrrd"]
        for extra, line in [
                (["--seed=5"], "rank 1: --seed is 5 here but 1 on rank 0"),
                (["--size=20"], "rank 1: --size is 20x20 here but 16x16 on rank 0"),
                (["--tf=head"], "rank 1: --tf is head here but ramp:0.1,0.9,1 on rank 0"),
                (["--frames=3", "--output=" + os.path.join(tmp, "f%d.png")],
                 "rank 1: --frames is 3 here but 1 on rank 0")]:
            expect_failure(two(vol, vol + extra), "rf-render: " + line + agree_tail, [out],
                           "rf-render: " + line + agree_tail)
        # --frames on the last of three ranks only: a hang before.
        expect_failure(two(vol, vol + ["--frames=2", "--output=" + os.path.join(tmp, "g%d.png")], 2, 1),
                       "rf-render: rank 2: --frames is 2 here but 1 on rank 0" + agree_tail, [out])
        shm = base + ["--provider=shm", "--volume=v.nrrd"]
        expect_failure(two(vol, shm), "rf-render: rank 1: --provider is shm here but mpi on rank 0" +
                       agree_tail, [out])
        expect_failure(two(shm, vol), "rf-render: rank 1: --provider is mpi here but shm on rank 0" +
                       agree_tail, [out])
        # Ranks that agree render; the same name on each, one file.
        run(two(vol, vol, 1, 1, a, a))
        assert os.path.exists(out)
        print("ok: agreeing ranks render")


if __name__ == "__main__":
    mode, args = sys.argv[1], sys.argv[2:]
    {"images": images, "tiny-cache": tiny_cache, "bad-input": bad_input,
     "disagree": disagree}[mode](*args)
