#!/usr/bin/env python3
"""Shadowed renders through rf-render, every provider against shm, bit for bit.

  shadows_cli.py mpi MPIRUN RF_RENDER RF_GEN NP
      rf-render --light --shadows under mpirun with NP ranks writes the PNG
      frames of --provider=shm --workers=NP, byte for byte, and every rank's
      counts equal the shm worker's: the eye sweep's (rays, samples,
      cells_needed, fetches, wasted, refetches, phases) and the light
      sweep's (stats 'light': rays, samples, cells_needed, fetches,
      refetches).
  shadows_cli.py disk RF_RENDER RF_GEN RF_BRICK
      the same renders from a brick store with --provider=disk at
      --cache=1 and --cache=3 write shm's PNG frames, byte for byte.

rf-render writes 8-bit PNG only (no float output), so the frames are
compared as PNG files; the float images are compared by the C tests
(test_shadows.c). The views are the edge ones: cameras along the axes
(azimuth 0, 90, 180, 270 at elevation 0), steep (elevation +-89), lights
along an axis, straight down and up, steep; odd image sizes (97x61, 61x97);
an odd volume (33x29x27); light grid spacings 1 to 4; shaded and unshaded,
parallel and perspective. Each case is checked to be shadowed (its frames
differ from the same render without --shadows).

Both sweeps are thrashless in every run, every worker: refetches == 0 and
light refetches == 0, light fetches <= light cells_needed (== under disk,
which has no home cells), one light ray per light-grid node, and the
counter identity fetches == cells_needed + wasted + refetches. MPI sends
one request and one reply per load of either sweep: messages ==
2 * (fetches + light fetches); the disk provider decompresses once per
load: decompressions == fetches + light fetches.

The light from a coarser level (disk mode, levels_checks): --shadow-level=1
and 2 from a store built with --levels=auto write shm's frames (shm computes
the level, disk reads the store's), its light counted in level cells; and
--shadow-level=auto, the default, picks level 0 (R 4) at 40 voxels a side
and level 1 (R 8) at 600 under shm and under a store with levels, level 0
(R 8) under a store without, as the stats' "light" reports.

A failing case names the case, the provider, the frame and the first
differing pixels.
"""
import json
import os
import subprocess
import sys
import tempfile
import zlib

TIMEOUT = 120

VOLUMES = {"head": "40,36,30", "spheres": "33,29,27"}

# (name, volume, cell, options); every case has --shadows added.
CASES = [
    ("axis cameras, light along -y", "head", 8,
     ["--size=97x61", "--azimuth=0", "--elevation=0", "--frames=4", "--rotate=90",
      "--light=0,0", "--shading", "--tf=head", "--cache=2"]),
    ("axis cameras, light along +x, unshaded", "spheres", 8,
     ["--size=61x97", "--azimuth=90", "--elevation=0", "--frames=4", "--rotate=90",
      "--light=90,0", "--tf=spheres", "--cache=3", "--shadow-res=3"]),
    ("steep camera up, light straight down", "head", 6,
     ["--size=97x61", "--azimuth=180", "--elevation=89", "--frames=2", "--rotate=90",
      "--light=0,90", "--shading", "--tf=head", "--cache=1", "--shadow-res=2"]),
    ("steep camera down, light from below", "spheres", 8,
     ["--size=97x61", "--azimuth=270", "--elevation=-89", "--light=180,-90", "--shading",
      "--tf=spheres", "--cache=4", "--shadow-res=1"]),
    ("light at el 89, camera along +y, perspective", "head", 8,
     ["--size=61x97", "--azimuth=0", "--elevation=0", "--projection=perspective",
      "--fov=40", "--frames=3", "--rotate=90", "--light=270,89", "--shading", "--tf=head",
      "--cache=2", "--shadow-res=3"]),
    ("light at el -89 along -x, across octants", "spheres", 8,
     ["--size=97x61", "--azimuth=45", "--elevation=-30", "--frames=3", "--rotate=135",
      "--light=270,-89", "--tf=spheres", "--cache=1", "--stripe=3"]),
    ("default light, several frames a phase", "head", 8,
     ["--size=97x61", "--frames=3", "--rotate=2", "--shading", "--tf=head", "--cache=3",
      "--stripe=5"]),
]

EYE = ["rays", "samples", "cells_needed", "fetches", "wasted_fetches", "refetches", "phases"]
LIGHT = ["rays", "samples", "cells_needed", "fetches", "refetches"]


def run(cmd):
    try:
        p = subprocess.run(cmd, capture_output=True, text=True, timeout=TIMEOUT)
    except subprocess.TimeoutExpired:
        sys.exit("HANG (timeout %ds): %s" % (TIMEOUT, " ".join(cmd)))
    if p.returncode != 0:
        sys.exit("failed (%d): %s\n%s%s" % (p.returncode, " ".join(cmd), p.stdout, p.stderr))
    return p


def png_pixels(path):
    """(width, height, channels, rows of bytes) of an 8-bit PNG rf-render wrote."""
    data = open(path, "rb").read()
    assert data[:8] == b"\x89PNG\r\n\x1a\n", path
    pos, idat, w = 8, b"", 0
    while pos < len(data):
        n = int.from_bytes(data[pos:pos + 4], "big")
        kind, body = data[pos + 4:pos + 8], data[pos + 8:pos + 8 + n]
        if kind == b"IHDR":
            w, h, depth, ctype = (int.from_bytes(body[0:4], "big"),
                                  int.from_bytes(body[4:8], "big"), body[8], body[9])
            assert depth == 8 and ctype in (2, 6), (path, depth, ctype)
            ch = 4 if ctype == 6 else 3
        elif kind == b"IDAT":
            idat += body
        pos += 12 + n
    raw, stride, rows, prev = zlib.decompress(idat), w * ch, [], bytearray(w * ch)
    for y in range(h):
        f, line = raw[y * (stride + 1)], bytearray(raw[y * (stride + 1) + 1:(y + 1) * (stride + 1)])
        for i in range(stride):
            a = line[i - ch] if i >= ch else 0
            b, c = prev[i], prev[i - ch] if i >= ch else 0
            if f == 1:
                line[i] = (line[i] + a) & 255
            elif f == 2:
                line[i] = (line[i] + b) & 255
            elif f == 3:
                line[i] = (line[i] + (a + b) // 2) & 255
            elif f == 4:
                p = a + b - c
                pa, pb, pc = abs(p - a), abs(p - b), abs(p - c)
                line[i] = (line[i] + (a if pa <= pb and pa <= pc else b if pb <= pc else c)) & 255
        rows.append(bytes(line))
        prev = line
    return w, h, ch, rows


def diff_report(a, b):
    """The differing pixels of two PNGs: count and the first few, (x, y) from the top left."""
    wa, ha, ca, ra = png_pixels(a)
    wb, hb, cb, rb = png_pixels(b)
    if (wa, ha, ca) != (wb, hb, cb):
        return "sizes differ: %dx%dx%d against %dx%dx%d" % (wa, ha, ca, wb, hb, cb)
    bad = [(x, y, ra[y][x * ca:(x + 1) * ca], rb[y][x * ca:(x + 1) * ca])
           for y in range(ha) for x in range(wa) if ra[y][x * ca:(x + 1) * ca] != rb[y][x * ca:(x + 1) * ca]]
    if not bad:
        return "same pixels, different PNG bytes"
    first = ", ".join("(%d,%d) %s vs %s" % (x, y, tuple(p), tuple(q)) for x, y, p, q in bad[:6])
    return "%d of %d pixels differ; first: %s" % (len(bad), wa * ha, first)


def nodes(size, res):
    n = 1
    for d in (int(x) for x in size.split(",")):
        n *= (d - 1 + res - 1) // res + 1
    return n


def shadow_res(opts):
    for o in opts:
        if o.startswith("--shadow-res="):
            return int(o.split("=")[1])
    return 4


def check_split(tag, per_worker, nodes_want):
    """The workers split the light sweep: one light ray per node in all."""
    rays = [w["light"]["rays"] for w in per_worker]
    assert sum(rays) == nodes_want, "%s: %s light rays, want %d nodes in all" % (
        tag, rays, nodes_want)


def check_worker(tag, w, exact_light):
    """Both sweeps of one worker thrashless; the counter identity."""
    light = w.get("light")
    assert light, "%s: no 'light' object in the stats of worker %s" % (tag, w.get("worker"))
    assert w["refetches"] == 0, "%s worker %d: eye refetches %d" % (tag, w["worker"], w["refetches"])
    assert light["refetches"] == 0, "%s worker %d: light refetches %d" % (
        tag, w["worker"], light["refetches"])
    assert light["samples"] > 0, tag
    if exact_light:
        assert light["fetches"] == light["cells_needed"], (tag, w["worker"], light)
    else:
        assert light["fetches"] <= light["cells_needed"], (tag, w["worker"], light)
    assert w["fetches"] == w["cells_needed"] + w["wasted_fetches"] + w["refetches"], (tag, w)


def render(cmd, pattern, stats):
    run(cmd + ["--output=" + pattern, "--stats=" + stats])
    with open(stats) as f:
        return json.load(f)


def prepare(rf_gen, tmp):
    vols = {}
    for name, size in VOLUMES.items():
        vols[name] = os.path.join(tmp, name + ".nrrd")
        run([rf_gen, name, "--size=" + size, "-o", vols[name]])
    return vols


def shm_reference(rf_render, vols, tmp, i, case, workers):
    """shm's frames and stats for case i, checked shadowed and thrashless."""
    name, vol, cell, opts = case
    common = [rf_render, "--volume=" + vols[vol], "--cell=%d" % cell, "--quiet"] + opts
    pat = os.path.join(tmp, "c%d-shm-%%02d.png" % i)
    # mpi fetches ahead (its fetches are not immediate); shm does too when told
    sj = render(common + ["--provider=shm", "--workers=%d" % workers, "--shadows",
                          "--fetch-ahead=always"], pat,
                os.path.join(tmp, "c%d-shm.json" % i))
    lit = os.path.join(tmp, "c%d-lit-%%02d.png" % i)
    render(common + ["--provider=shm", "--workers=%d" % workers], lit,
           os.path.join(tmp, "c%d-lit.json" % i))
    frames = sj["frames"]
    assert any(open(pat % f, "rb").read() != open(lit % f, "rb").read() for f in range(frames)), \
        "case %d (%s): --shadows changes no frame" % (i, name)
    want = nodes(VOLUMES[vol], shadow_res(opts))
    for w in sj["per_worker"]:
        check_worker("case %d (%s) shm" % (i, name), w, False)
    check_split("case %d (%s) shm" % (i, name), sj["per_worker"], want)
    return common, pat, sj, want


def same_frames(i, name, what, ref, got, frames):
    for f in range(frames):
        if open(ref % f, "rb").read() != open(got % f, "rb").read():
            sys.exit("case %d (%s): %s frame %d differs from shm: %s" %
                     (i, name, what, f, diff_report(ref % f, got % f)))


def mpi_mode(mpirun, rf_render, rf_gen, np):
    np = int(np)
    with tempfile.TemporaryDirectory() as tmp:
        vols = prepare(rf_gen, tmp)
        for i, case in enumerate(CASES):
            name = case[0]
            common, ref, sj, want = shm_reference(rf_render, vols, tmp, i, case, np)
            pat = os.path.join(tmp, "c%d-mpi-%%02d.png" % i)
            mj = render([mpirun, "--oversubscribe", "-np", str(np)] + common +
                        ["--provider=mpi", "--shadows"], pat, os.path.join(tmp, "c%d-mpi.json" % i))
            assert mj["provider"] == "mpi" and mj["workers"] == np and mj["frames"] == sj["frames"]
            same_frames(i, name, "mpi np %d" % np, ref, pat, sj["frames"])
            assert len(mj["per_worker"]) == np
            loads = 0
            for r, (x, y) in enumerate(zip(sj["per_worker"], mj["per_worker"])):
                tag = "case %d (%s) rank %d" % (i, name, r)
                check_worker(tag + " mpi", y, False)
                for k in EYE:
                    assert x[k] == y[k], "%s %s: shm %s mpi %s" % (tag, k, x[k], y[k])
                for k in LIGHT:
                    assert x["light"][k] == y["light"][k], "%s light %s: shm %s mpi %s" % (
                        tag, k, x["light"][k], y["light"][k])
                loads += y["fetches"] + y["light"]["fetches"]
            check_split("case %d (%s) mpi" % (i, name), mj["per_worker"], want)
            assert mj["messages"] == 2 * loads, "case %d: %d messages for %d loads" % (
                i, mj["messages"], loads)
            if np > 1:
                assert sum(w["light"]["fetches"] for w in mj["per_worker"]) > 0, case
            print("case %d (%s): %d frames identical at %d ranks, counts equal to shm's, "
                  "%d eye + %d light fetches, no refetch" %
                  (i, name, sj["frames"], np, mj["fetches"], mj["light"]["fetches"]))
        # the light from level 2: every rank makes its cells' part; its cells are local copies
        opts = [rf_render, "--volume=" + vols["head"], "--cell=8", "--quiet", "--size=61x47",
                "--shading", "--tf=head", "--frames=2", "--rotate=90", "--shadows",
                "--shadow-level=2", "--shadow-res=8", "--cache=2"]
        ref = os.path.join(tmp, "lv-shm-%02d.png")
        sj = render(opts + ["--provider=shm", "--workers=%d" % np], ref, os.path.join(tmp, "lv.json"))
        pat = os.path.join(tmp, "lv-mpi-%02d.png")
        mj = render([mpirun, "--oversubscribe", "-np", str(np)] + opts + ["--provider=mpi"], pat,
                    os.path.join(tmp, "lv-mpi.json"))
        assert light_of(mj) == (8, 2) and light_of(sj) == (8, 2), (mj["light"], sj["light"])
        same_frames(0, "light from level 2", "mpi np %d" % np, ref, pat, 2)
        for x, y in zip(sj["per_worker"], mj["per_worker"]):  # a rank may own no slab
            lx, ly = x.get("light", {}), y.get("light", {})
            assert [lx.get(k) for k in LIGHT] == [ly.get(k) for k in LIGHT], ("level 2", lx, ly)
        assert mj["messages"] == 2 * mj["fetches"], (mj["messages"], mj["fetches"])
        print("light from level 2: %d ranks write shm's frames, light counts equal, its %d level "
              "cells copied locally (no message)" % (np, mj["light"]["fetches"]))
        # from a brick store: the ranks read level 2 from its pyramid; from a store
        # without levels each rank makes its cells' part, as from the file
        rf_brick = os.path.join(os.path.dirname(rf_render), "rf-brick")
        for tag, extra in (("levels", ["--levels=auto"]), ("flat", [])):
            store = os.path.join(tmp, "head-%s.rfb" % tag)
            run([rf_brick, "build", vols["head"], "-o", store, "--cell=8"] + extra)
            sopts = [a if not a.startswith("--volume=") else "--volume=" + store for a in opts]
            pat = os.path.join(tmp, "lv-%s-mpi-%%02d.png" % tag)
            mj = render([mpirun, "--oversubscribe", "-np", str(np)] + sopts + ["--provider=mpi"],
                        pat, os.path.join(tmp, "lv-%s.json" % tag))
            assert light_of(mj) == (8, 2), (tag, mj["light"])
            same_frames(0, "light from level 2, %s store" % tag, "mpi np %d" % np, ref, pat, 2)
            assert mj["light"]["fetches"] == sj["light"]["fetches"], (tag, mj["light"], sj["light"])
        print("light from level 2 of a store, with levels and without: shm's frames")
        # the auto level under mpi: 600 voxels a side asks for level 1 (R 8), which the
        # cell edge 8 allows; the ranks render shm's frames with it
        wide = os.path.join(tmp, "wide.nrrd")
        run([rf_gen, "spheres", "--size=600,12,10", "-o", wide])
        opts = [rf_render, "--volume=" + wide, "--cell=8", "--quiet", "--size=64x16", "--shading",
                "--tf=spheres", "--shadows"]
        ref = os.path.join(tmp, "wa-shm-%02d.png")
        sj = render(opts + ["--workers=%d" % np], ref, os.path.join(tmp, "wa.json"))
        pat = os.path.join(tmp, "wa-mpi-%02d.png")
        mj = render([mpirun, "--oversubscribe", "-np", str(np)] + opts + ["--provider=mpi"], pat,
                    os.path.join(tmp, "wa-mpi.json"))
        assert light_of(sj) == (8, 1) and light_of(mj) == (8, 1), (sj["light"], mj["light"])
        same_frames(0, "auto level", "mpi np %d" % np, ref, pat, 1)
        assert sj["light"]["rays"] == mj["light"]["rays"], (sj["light"], mj["light"])
        print("--shadow-level=auto at 600 voxels: level 1 (R 8) at %d ranks, shm's frame" % np)


def light_of(stats):
    return stats["light"]["shadow_res"], stats["light"]["level"]


def levels_checks(rf_render, rf_gen, rf_brick, tmp, vols):
    """The light from a coarser level: disk against shm; the auto level."""
    store = os.path.join(tmp, "head-levels.rfb")
    run([rf_brick, "build", vols["head"], "-o", store, "--cell=8", "--levels=auto"])
    base = [rf_render, "--quiet", "--cell=8", "--size=61x47", "--shading", "--tf=head",
            "--frames=2", "--rotate=90", "--light=-60,45", "--shadows"]
    for level, res in ((1, 2), (2, 4), (2, 8)):
        tag = "--shadow-level=%d --shadow-res=%d" % (level, res)
        opts = ["--shadow-level=%d" % level, "--shadow-res=%d" % res]
        ref = os.path.join(tmp, "lv%d-%d-shm-%%02d.png" % (level, res))
        sj = render(base + opts + ["--volume=" + vols["head"], "--workers=2"], ref,
                    os.path.join(tmp, "lv-shm.json"))
        assert light_of(sj) == (res, level), (tag, sj["light"])
        for cache in (1, 4):
            pat = os.path.join(tmp, "lv%d-%d-disk%d-%%02d.png" % (level, res, cache))
            dj = render(base + opts + ["--volume=" + store, "--provider=disk", "--workers=2",
                                       "--cache=%d" % cache], pat, os.path.join(tmp, "lv-disk.json"))
            assert light_of(dj) == (res, level), (tag, dj["light"])
            same_frames(0, tag, "disk --cache=%d" % cache, ref, pat, 2)
            for w in dj["per_worker"]:
                check_worker(tag + " disk", w, True)
            coarse = ",".join(str(-(-int(d) // 2 ** level)) for d in VOLUMES["head"].split(","))
            check_split(tag + " disk", dj["per_worker"], nodes(coarse, res >> level))
        # shm from the store reads the level from its pyramid: the same frames
        pat = os.path.join(tmp, "lv%d-%d-shmstore-%%02d.png" % (level, res))
        mj = render(base + opts + ["--volume=" + store, "--workers=2"], pat,
                    os.path.join(tmp, "lv-shmstore.json"))
        same_frames(0, tag, "shm from the store", ref, pat, 2)
        assert mj["light"] == {**sj["light"], "light_s": mj["light"]["light_s"]}, (
            tag, mj["light"], sj["light"])
        print("%s: disk at C=1 and C=4 writes shm's frames, the light in level-%d cells" %
              (tag, level))
    # the auto level: by the volume's size and what the provider can serve
    sj = render(base + ["--volume=" + vols["head"]], os.path.join(tmp, "a-%02d.png"),
                os.path.join(tmp, "a.json"))
    assert light_of(sj) == (4, 0), sj["light"]
    wide = os.path.join(tmp, "wide.nrrd")
    run([rf_gen, "spheres", "--size=600,12,10", "-o", wide])
    wide_lv, wide_flat = os.path.join(tmp, "wide-lv.rfb"), os.path.join(tmp, "wide.rfb")
    run([rf_brick, "build", wide, "-o", wide_lv, "--cell=8", "--levels=auto"])
    run([rf_brick, "build", wide, "-o", wide_flat, "--cell=8"])
    small = [a for a in base if a not in ("--tf=head", "--frames=2", "--rotate=90")] + [
        "--tf=spheres", "--size=64x16"]
    ref = os.path.join(tmp, "w-shm-%02d.png")
    sj = render(small + ["--volume=" + wide], ref, os.path.join(tmp, "w.json"))
    assert light_of(sj) == (8, 1), sj["light"]
    pat = os.path.join(tmp, "w-disk-%02d.png")
    dj = render(small + ["--volume=" + wide_lv, "--provider=disk"], pat, os.path.join(tmp, "wd.json"))
    assert light_of(dj) == (8, 1), dj["light"]
    same_frames(0, "auto level", "disk", ref, pat, 1)
    fj = render(small + ["--volume=" + wide_flat, "--provider=disk"], os.path.join(tmp, "wf-%02d.png"),
                os.path.join(tmp, "wf.json"))
    assert light_of(fj) == (8, 0), fj["light"]
    print("--shadow-level=auto: level 0 at 40 voxels, level 1 (R 8) at 600 under shm and a store "
          "with levels (the same frames), level 0 (R 8) under a store without")


def disk_mode(rf_render, rf_gen, rf_brick):
    with tempfile.TemporaryDirectory() as tmp:
        vols = prepare(rf_gen, tmp)
        levels_checks(rf_render, rf_gen, rf_brick, tmp, vols)
        stores = {}
        for i, case in enumerate(CASES):
            name, vol, cell, opts = case
            key = (vol, cell)
            if key not in stores:
                stores[key] = os.path.join(tmp, "%s-%d.rfb" % key)
                run([rf_brick, "build", vols[vol], "-o", stores[key], "--cell=%d" % cell])
            common, ref, sj, want = shm_reference(rf_render, vols, tmp, i, case, 2)
            for cache in (1, 3):
                pat = os.path.join(tmp, "c%d-disk%d-%%02d.png" % (i, cache))
                args = [a for a in common if not a.startswith(("--volume=", "--cache="))]
                dj = render(args + ["--volume=" + stores[key], "--provider=disk", "--workers=2",
                                    "--cache=%d" % cache, "--shadows"], pat,
                            os.path.join(tmp, "c%d-disk%d.json" % (i, cache)))
                assert dj["provider"] == "disk" and dj["cache_cells"] == cache
                same_frames(i, name, "disk --cache=%d" % cache, ref, pat, sj["frames"])
                for w in dj["per_worker"]:
                    check_worker("case %d (%s) disk C=%d" % (i, name, cache), w, True)
                    assert w["light"]["fetches"] > 0
                    assert w["decompressions"] == w["fetches"] + w["light"]["fetches"], (
                        "case %d disk C=%d worker %d: %d decompressions for %d + %d loads" %
                        (i, cache, w["worker"], w["decompressions"], w["fetches"],
                         w["light"]["fetches"]))
                check_split("case %d (%s) disk C=%d" % (i, name, cache), dj["per_worker"], want)
                print("case %d (%s): disk C=%d, %d frames identical to shm, %d eye + %d light "
                      "loads, no refetch" % (i, name, cache, sj["frames"], dj["fetches"],
                                             dj["light"]["fetches"]))


if __name__ == "__main__":
    mode, args = sys.argv[1], sys.argv[2:]
    {"mpi": mpi_mode, "disk": disk_mode}[mode](*args)
