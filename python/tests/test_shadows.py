"""Shadows from Python: a directional light and the light sweep's shadows,
bit-identical to rf-render's PNG for the same options (edge lights, a
coarser light level, the disk provider from a store's pyramid), the auto
level and spacing chosen as rf-render chooses them, the light's own
counters in the stats, and the error each bad option must get."""

import json

import numpy as np
import pytest

import rayfront
from conftest import make_volume, read_png, run_tool


def cli(opts):
    """The light options as rf-render's, the rest by name."""
    args = []
    for k, v in opts.items():
        if k == "size":
            args.append(f"--size={v[0]}x{v[1]}")
        elif k == "light":
            args.append(f"--light={v[0]!r},{v[1]!r}")
        elif k in ("shadows", "shading"):
            if v:
                args.append("--" + k)
        else:
            args.append(f"--{k.replace('_', '-')}={v}")
    return args


def rf_render(tools, tmp_path, volume_args, opts):
    png, stats = tmp_path / "f.png", tmp_path / "f.json"
    run_tool(tools, "rf-render", *volume_args, *cli(opts), f"--output={png}", f"--stats={stats}",
             "--quiet")
    with open(stats) as f:
        return read_png(png), json.load(f)


def write_raw(tmp_path, a):
    path = tmp_path / "vol.raw"
    np.ascontiguousarray(a).tofile(path)
    z, y, x = a.shape
    return [f"--volume={path}", f"--dims={x},{y},{z}", f"--dtype={a.dtype.name}"]


CASES = {
    "default light, shaded": dict(size=(40, 32), shading=True, shadows=True),
    "light along +x, unshaded": dict(size=(33, 41), shadows=True, light=(90.0, 0.0),
                                     azimuth=0.0, elevation=0.0),
    "light straight down, steep camera": dict(size=(36, 36), shading=True, shadows=True,
                                              light=(0.0, 90.0), azimuth=180.0, elevation=89.0),
    "light only, no shadows": dict(size=(40, 32), shading=True, light=(200.0, -70.0)),
    "level 1, spacing 2, workers 2": dict(size=(37, 29), shading=True, shadows=True,
                                         shadow_level=1, shadow_res=2, light=(-30.0, 60.0),
                                         workers=2, cell=8),
    "level 2, perspective": dict(size=(32, 32), shadows=True, shadow_level=2, shadow_res=4,
                                 projection="perspective", fov=40.0, azimuth=270.0),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_matches_rf_render(tools, tmp_path, case):
    a = make_volume(np.uint8, (21, 26, 30))
    opts = dict(CASES[case])
    want, stats = rf_render(tools, tmp_path, write_raw(tmp_path, a), opts)
    got, st = rayfront.render(a, stats=True, **opts)
    assert np.array_equal(got, want), case
    if opts.get("shadows"):
        assert st["light"] == {**stats["light"], "light_s": st["light"]["light_s"]}
        assert st["light"]["fetches"] == st["light"]["cells_needed"]  # thrashless
        assert st["light"]["level"] == opts.get("shadow_level", 0)
        # shadowed: not the same picture as the light alone
        lit = rayfront.render(a, **{**opts, "shadows": False,
                                     "light": opts.get("light", (-60.0, 45.0)),
                                     "shadow_level": 0})
        assert not np.array_equal(got, lit)
    else:
        assert "light" not in st and "light" not in stats


def test_auto_level_by_size(tools, tmp_path):
    """A volume over 512 voxels on an axis gets the light from level 1, 8
    voxels apart, in Python as in rf-render; an explicit spacing keeps its
    own value and the level follows it."""
    a = make_volume(np.uint8, (6, 5, 600))
    opts = dict(size=(64, 16), shading=True, shadows=True, azimuth=0.0, elevation=0.0)
    want, stats = rf_render(tools, tmp_path, write_raw(tmp_path, a), opts)
    got, st = rayfront.render(a, stats=True, **opts)
    assert np.array_equal(got, want)
    assert (st["light"]["level"], st["light"]["shadow_res"]) == (1, 8)
    assert (stats["light"]["level"], stats["light"]["shadow_res"]) == (1, 8)
    _, st = rayfront.render(a, stats=True, shadow_res=3, **opts)  # odd: level 0
    assert (st["light"]["level"], st["light"]["shadow_res"]) == (0, 3)
    _, st = rayfront.render(a, stats=True, shadow_level=0, **opts)
    assert (st["light"]["level"], st["light"]["shadow_res"]) == (0, 4)


def test_store_pyramid(tools, tmp_path):
    """The disk provider reads the coarser light level from the store's
    pyramid: the same bits as shm computing it, and as rf-render; a store
    without the level is refused, naming it."""
    a = make_volume(np.uint8, (24, 20, 28))
    store = rayfront.Store.build(a, tmp_path / "lv.rfb", cell=8, levels="auto")
    opts = dict(size=(30, 30), shading=True, shadows=True, shadow_level=1, workers=2, cache=3)
    want, stats = rf_render(tools, tmp_path, ["--provider=disk", f"--volume={store.path}"], opts)
    got, st = rayfront.render(store, stats=True, **opts)
    assert np.array_equal(got, want)
    assert st["light"]["fetches"] == stats["light"]["fetches"] > 0
    assert np.array_equal(rayfront.render(a, cell=8, **opts), want)
    flat = rayfront.Store.build(a, tmp_path / "flat.rfb", cell=8)
    with pytest.raises(rayfront.Error, match="flat.rfb.*1 level"):
        rayfront.render(flat, **opts)
    # auto on the flat store: the level the store has (0), as rf-render
    auto = {k: v for k, v in opts.items() if k != "shadow_level"}
    want, _ = rf_render(tools, tmp_path, ["--provider=disk", f"--volume={flat.path}"], auto)
    assert np.array_equal(rayfront.render(flat, **auto), want)


BAD = [
    (dict(light="up"), "RF_EINVAL", "light"),
    (dict(light=(10.0,)), "RF_EINVAL", "light"),
    (dict(light=(0.0, 91.0)), "RF_ERANGE", "light"),
    (dict(light=(float("nan"), 0.0)), "RF_ERANGE", "light"),
    (dict(shadows=1), "RF_EINVAL", "shadows"),
    (dict(shadows=True, shadow_res=0), "RF_ERANGE", "shadow_res"),
    (dict(shadows=True, shadow_res=1025), "RF_ERANGE", "shadow_res"),
    (dict(shadows=True, shadow_res="fine"), "RF_EINVAL", "shadow_res"),
    (dict(shadows=True, shadow_level=11), "RF_ERANGE", "shadow_level"),
    (dict(shadows=True, shadow_level=-1), "RF_ERANGE", "shadow_level"),
    (dict(shadow_level=1), "RF_EINVAL", "only with shadows"),
    (dict(shadows=True, shadow_level=3), "RF_EINVAL", "multiple of 2\\^3"),
]


@pytest.mark.parametrize("opts,status,what", BAD, ids=[str(b[0]) for b in BAD])
def test_bad_options(opts, status, what):
    a = make_volume(np.uint8, (8, 8, 8))
    with pytest.raises(rayfront.ArgumentError, match=what) as e:
        rayfront.render(a, size=8, **opts)
    assert e.value.status == status
