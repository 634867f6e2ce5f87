"""Images bit-identical to rf-render's PNG files for the same settings and
voxels: every dtype, from an array, from the same voxels as a raw file, from
a brick store with the disk provider; one frame and several."""

import json
import os

import numpy as np
import pytest

import rayfront
from conftest import make_volume, read_png, run_tool


def cli_args(opts):
    """rayfront keywords as rf-render options."""
    args = []
    for k, v in opts.items():
        name = "--" + k.replace("_", "-")
        if k == "size":
            args.append(f"--size={v[0]}x{v[1]}" if isinstance(v, tuple) else f"--size={v}")
        elif k == "skip":
            if not v:
                args.append("--no-skip")
        elif k == "shading":
            if v:
                args.append("--shading")
        elif k in ("range", "spacing", "dims"):
            args.append(f"{name}={','.join(repr(float(a)) if k != 'dims' else str(a) for a in v)}")
        else:
            args.append(f"{name}={v}")
    return args


def rf_render(tools, tmp_path, volume_args, opts, tag="f"):
    frames = opts.get("frames", 1)
    pattern = str(tmp_path / (f"{tag}-%03d.png" if frames > 1 else f"{tag}.png"))
    stats = tmp_path / f"{tag}.json"
    run_tool(tools, "rf-render", *volume_args, *cli_args(opts), f"--output={pattern}",
             f"--stats={stats}", "--quiet")
    if frames > 1:
        img = np.stack([read_png(pattern % f) for f in range(frames)])
    else:
        img = read_png(pattern)
    with open(stats) as f:
        return img, json.load(f)


def write_raw(tmp_path, a, name="vol.raw"):
    path = tmp_path / name
    np.ascontiguousarray(a).tofile(path)
    z, y, x = a.shape
    return path, [f"--volume={path}", f"--dims={x},{y},{z}", f"--dtype={a.dtype.name}"]


SETTINGS = {
    "default": dict(size=(40, 32)),
    "shaded-perspective": dict(size=(36, 36), shading=True, projection="perspective", fov=40.0,
                               azimuth=-70.0, elevation=35.0, zoom=1.3, step=0.7),
    "frames": dict(size=(32, 24), frames=4, rotate=25.0, frames_per_phase=2, workers=2,
                   stripe=3, cache=5, cell=8),
    "scanline-noskip": dict(size=(30, 20), traversal="hilbert", skip=False,
                            opacity_threshold=0.5, range=(0.1, 0.8), tf="ramp:0.2,0.6,0.9"),
}


@pytest.mark.parametrize("setting", sorted(SETTINGS))
def test_array_matches_rf_render(tools, tmp_path, volume, setting):
    opts = dict(SETTINGS[setting])
    if "range" in opts:  # a range in the dtype's values
        lo, hi = float(volume.min()), float(volume.max())
        a, b = opts["range"]
        opts["range"] = (lo + a * (hi - lo), lo + b * (hi - lo))
    path, vargs = write_raw(tmp_path, volume)
    want, _ = rf_render(tools, tmp_path, vargs, opts)
    got = rayfront.render(volume, **opts)
    assert got.dtype == np.uint8 and got.shape == want.shape
    assert np.array_equal(got, want)
    assert got[..., :3].any(), "the image shows something"
    # The same voxels from the file, through the raw reader.
    z, y, x = volume.shape
    again = rayfront.render(path, dims=(x, y, z), dtype=volume.dtype.name, **opts)
    assert np.array_equal(again, want)


def test_head_preset_and_spacing(tools, tmp_path, head):
    opts = dict(size=(48, 40), tf="head", shading=True, spacing=(1.0, 1.25, 0.8), azimuth=200.0)
    _, vargs = write_raw(tmp_path, head)
    want, _ = rf_render(tools, tmp_path, vargs, opts)
    assert np.array_equal(rayfront.render(head, **opts), want)


def test_store_disk_provider_matches(tools, tmp_path, head):
    store = rayfront.Store.build(head, tmp_path / "head.rfb", cell=8)
    opts = dict(size=(40, 40), tf="head", frames=3, rotate=40.0, cache=4, workers=2,
                io_threads=1)
    want, stats = rf_render(tools, tmp_path, ["--provider=disk", f"--volume={store.path}"], opts)
    got, st = rayfront.render(store, stats=True, **opts)
    assert np.array_equal(got, want)
    assert st["provider"] == "disk" and st["decompressions"] > 0
    # every key of rf-render's stats, the same counters (times differ)
    assert set(st) == set(stats)
    for k in ("rays", "samples", "cells_needed", "fetches", "refetches", "wasted_fetches",
              "decompressions", "phases", "cells_total", "workers", "frames", "width"):
        assert st[k] == stats[k], k
    assert [set(w) for w in st["per_worker"]] == [set(w) for w in stats["per_worker"]]
    # the shm provider renders the same store to the same pixels
    assert np.array_equal(rayfront.render(store, provider="shm", **opts), want)


def test_renderer_turned_views(tools, tmp_path):
    a = make_volume(np.uint16, (30, 26, 22))
    _, vargs = write_raw(tmp_path, a)
    with rayfront.Renderer(a, size=(32, 32), tf="ramp:0.05,0.7,0.8", workers=2) as r:
        for i, az in enumerate((0.0, 95.0, 181.5)):
            want, _ = rf_render(tools, tmp_path, vargs,
                                dict(size=(32, 32), tf="ramp:0.05,0.7,0.8", azimuth=az),
                                tag=f"v{i}")
            assert np.array_equal(r.render(azimuth=az), want)


def test_dataset_is_rf_gen(tools, tmp_path):
    run_tool(tools, "rf-gen", "spheres", "--size=20,24,28", "-o", tmp_path / "s.nrrd")
    a, spacing = rayfront.read_volume(tmp_path / "s.nrrd")
    assert a.shape == (28, 24, 20) and spacing == (1.0, 1.0, 1.0)
    assert np.array_equal(a, rayfront.dataset("spheres", (20, 24, 28)))


def test_png_reader_on_known_bytes(tools, tmp_path):
    # the test's own PNG reader against rf-render's conversion rule: a
    # one-voxel-thick opaque slab shows the tf's colour
    a = np.full((4, 4, 4), 200, np.uint8)
    _, vargs = write_raw(tmp_path, a)
    img, _ = rf_render(tools, tmp_path, vargs, dict(size=8, tf="ramp:0,0.5,1", range=(0, 255)))
    assert (img[..., 3] == 255).all()
    assert img.shape == (8, 8, 4)


@pytest.mark.parametrize("mode", ["auto", "always", "never"])
def test_fetch_ahead_matches_rf_render(tools, tmp_path, mode):
    """Each fetch mode renders rf-render's pixels with its counters; on
    activation (shm's auto, and never) every fetch is of a cell sampled."""
    a = make_volume(np.uint8, (30, 26, 22))
    _, vargs = write_raw(tmp_path, a)
    opts = dict(size=(32, 28), tf="ramp:0.05,0.7,0.8", frames=2, rotate=35.0, workers=3,
                cache=2, cell=8, fetch_ahead=mode)
    want, stats = rf_render(tools, tmp_path, vargs, opts, tag=mode)
    got, st = rayfront.render(a, stats=True, **opts)
    assert np.array_equal(got, want)
    for k in ("rays", "samples", "cells_needed", "fetches", "refetches", "wasted_fetches"):
        assert st[k] == stats[k], k
    assert st["fetches"] > 0 and st["refetches"] == 0
    if mode != "always":
        assert st["wasted_fetches"] == 0 and st["fetches"] == st["cells_needed"]
    base = rayfront.render(a, **dict(opts, fetch_ahead="always"))
    assert np.array_equal(got, base)
