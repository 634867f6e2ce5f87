"""RayFront: parallel, out-of-core volume ray casting with an advancing ray-front.

Render a numpy array, a volume file or a brick store into a numpy ``uint8``
RGBA image, exactly the pixels ``rf-render`` writes to its PNG files::

    import rayfront
    head = rayfront.dataset("head", 128)            # (z, y, x) uint8
    img = rayfront.render(head, tf="head", shading=True)   # (256, 256, 4)

The keyword names and defaults are rf-render's options (``--frames-per-phase``
is ``frames_per_phase``, ``--no-skip`` is ``skip=False``). A
:class:`Renderer` keeps the volume cut into cells, the providers and their
cached cells between calls, so turning the view is cheap; :func:`render` is a
one-shot Renderer. Rendering releases the GIL and Ctrl-C stops it cleanly.
"""

from __future__ import annotations

import math
import operator
import os
import sys
import threading
import time

import numpy as np

from . import _rayfront as _rf

__version__ = _rf.version

__all__ = [
    "render",
    "Renderer",
    "Store",
    "presets",
    "dataset",
    "read_volume",
    "Error",
    "ArgumentError",
    "NotFoundError",
    "FormatError",
    "CorruptError",
    "InputOutputError",
    "OutOfMemoryError",
    "NotSupportedError",
    "ProviderError",
    "Cancelled",
    "DTYPES",
]

# ---------------------------------------------------------------------------
# Errors


class Error(Exception):
    """A failure reported by the library.

    ``str(e)`` is the library's one line followed by the status name, e.g.
    ``"head.nrrd: no such file [RF_ENOENT]"``. Attributes: ``message`` (the
    line), ``code`` (the negative status number) and ``status`` (its name,
    ``"RF_ENOENT"``). Subclasses also derive from the builtin that fits, so
    ``except FileNotFoundError`` or ``except ValueError`` work as usual.
    """

    message: str = ""
    code: int = 0
    status: str = ""


class ArgumentError(Error, ValueError):
    """A bad argument or value out of range (RF_EINVAL, RF_ERANGE, RF_EDTYPE,
    RF_EOVERFLOW)."""


class NotFoundError(Error, FileNotFoundError):
    """A missing file (RF_ENOENT)."""


class FormatError(Error, ValueError):
    """A malformed, truncated or unsupported file (RF_EFORMAT, RF_ETRUNC,
    RF_EVERSION)."""


class CorruptError(FormatError):
    """Data whose checksum does not hold (RF_ECORRUPT)."""


class InputOutputError(Error, OSError):
    """A read or write that failed (RF_EIO, RF_EWRITE)."""


class OutOfMemoryError(Error, MemoryError):
    """An allocation that failed (RF_ENOMEM)."""


class NotSupportedError(Error, NotImplementedError):
    """An operation the back-end does not have (RF_ENOTSUP)."""


class ProviderError(Error, RuntimeError):
    """A cell provider, thread, compression or peer failure (RF_EPROVIDER,
    RF_ETHREAD, RF_ECOMPRESS, RF_EPEER)."""


class Cancelled(Error):
    """The render was stopped by :meth:`Renderer.cancel` (RF_EABORT). Ctrl-C
    raises ``KeyboardInterrupt`` instead, once the workers have stopped."""


_ERRORS_BY_CODE = {
    -1: ArgumentError,  # RF_EINVAL
    -2: OutOfMemoryError,  # RF_ENOMEM
    -3: InputOutputError,  # RF_EIO
    -4: NotFoundError,  # RF_ENOENT
    -5: FormatError,  # RF_EFORMAT
    -6: FormatError,  # RF_ETRUNC
    -7: CorruptError,  # RF_ECORRUPT
    -8: FormatError,  # RF_EVERSION
    -9: ArgumentError,  # RF_EOVERFLOW
    -10: ArgumentError,  # RF_EDTYPE
    -11: ArgumentError,  # RF_ERANGE
    -12: NotSupportedError,  # RF_ENOTSUP
    -13: ProviderError,  # RF_EPROVIDER
    -14: ProviderError,  # RF_ETHREAD
    -15: ProviderError,  # RF_ECOMPRESS
    -16: InputOutputError,  # RF_EWRITE
    -17: ProviderError,  # RF_EPEER
    -18: Cancelled,  # RF_EABORT
}
_rf._set_error_classes(Error, _ERRORS_BY_CODE)


def _fail(code: int, line: str) -> Error:
    name, _ = _rf.status_name(code)
    cls = _ERRORS_BY_CODE.get(code, Error)
    e = cls(f"{line} [{name}]")
    e.message, e.code, e.status = line, code, name
    return e


def _bad(line: str) -> Error:
    return _fail(-1, line)


def _range(line: str) -> Error:
    return _fail(-11, line)


# ---------------------------------------------------------------------------
# Options: rf-render's names, defaults and ranges

#: The voxel types the engine takes (native byte order).
DTYPES = ("uint8", "uint16", "int16", "float32")

_VIEW_DEFAULTS = {
    "size": 256,
    "azimuth": 30.0,
    "elevation": 20.0,
    "zoom": 1.0,
    "projection": "parallel",
    "fov": 30.0,
    "step": None,
    "level": 0,
    "tf": "ramp:0.1,0.9,1",
    "range": None,
    "shading": False,
    "frames": 1,
    "rotate": 1.0,
    "frames_per_phase": "auto",
    "cache": 64,
    "stripe": "auto",
    "traversal": "rayfront",
    "fetch_ahead": "auto",
    "skip": True,
    "opacity_threshold": 0.99,
    "light": None,
    "shadows": False,
    "shadow_res": "auto",
    "shadow_level": "auto",
    "stats": False,
    "progress": None,
}
#: The coarsest light level (RF_SHADOW_LEVEL_MAX) and the default light grid
#: spacing at level 0 (RF_SHADOW_RES_DEFAULT).
_SHADOW_LEVEL_MAX, _SHADOW_RES = 10, 4
_OPEN_OPTIONS = ("provider", "cell", "workers", "seed", "io_threads", "spacing", "dims", "dtype")
_TRAVERSALS = ("rayfront", "scanline", "spiral", "hilbert")
_FETCH_AHEAD = ("auto", "always", "never")
_PROJECTIONS = ("parallel", "perspective")


def _int(name, v, lo, hi):
    if isinstance(v, bool):
        raise _bad(f"{name}: {v!r} is not an integer")
    try:
        i = operator.index(v)
    except TypeError:
        raise _bad(f"{name}: {v!r} is not an integer") from None
    if not lo <= i <= hi:
        raise _range(f"{name}: {i} is not an integer in [{lo}, {hi}]")
    return i


def _num(name, v, ok=lambda x: True, what="a finite number"):
    if isinstance(v, bool):
        raise _bad(f"{name}: {v!r} is not a number")
    try:
        x = float(v)
    except (TypeError, ValueError):
        raise _bad(f"{name}: {v!r} is not a number") from None
    if not math.isfinite(x) or not ok(x):
        raise _range(f"{name}: {v!r} is not {what}")
    return x


def _choice(name, v, names):
    if not isinstance(v, str) or v not in names:
        raise _bad(f"{name}: {v!r} is not one of {', '.join(names)}")
    return v


def _flag(name, v):
    if not isinstance(v, (bool, np.bool_)):
        raise _bad(f"{name}: {v!r} is not True or False")
    return bool(v)


def _size(v):
    if isinstance(v, (tuple, list)):
        if len(v) != 2:
            raise _bad(f"size: {v!r} is not an int or (width, height)")
        return _int("size", v[0], 1, 16384), _int("size", v[1], 1, 16384)
    n = _int("size", v, 1, 16384)
    return n, n


def _triple(name, v, positive_int=False):
    try:
        t = tuple(v)
    except TypeError:
        t = ()
    if len(t) != 3:
        raise _bad(f"{name}: {v!r} is not three numbers (x, y, z)")
    if positive_int:
        return tuple(_int(name, a, 1, 2**31 - 1) for a in t)
    return tuple(_num(name, a, lambda x: x > 0, "a number > 0") for a in t)


def _tf_spec(v):
    if isinstance(v, os.PathLike):
        return "file:" + os.fspath(v)
    if not isinstance(v, str) or not v:
        raise _bad(f"tf: {v!r} is not a transfer-function spec (see rayfront.presets())")
    return v


def _view(options):
    """Check the view options; returns the keywords of _Renderer.render."""
    o = options
    w, h = _size(o["size"])
    rng = o["range"]
    if rng is not None:
        try:
            lo, hi = rng
        except (TypeError, ValueError):
            raise _bad(f"range: {rng!r} is not (lo, hi)") from None
        lo, hi = _num("range", lo), _num("range", hi)
        if not lo < hi:
            raise _range(f"range: {rng!r} needs lo < hi")
        rng = (lo, hi)
    fpp = o["frames_per_phase"]
    if isinstance(fpp, str):
        if fpp != "auto":
            raise _bad(f"frames_per_phase: {fpp!r} is not 'auto' or an integer in [1, 100000]")
        fpp = 0
    else:
        fpp = _int("frames_per_phase", fpp, 1, 100000)
    progress = o["progress"]
    if progress is not None and not callable(progress):
        raise _bad("progress: must be callable (done, total) or None")
    return dict(
        width=w,
        height=h,
        frames=_int("frames", o["frames"], 1, 100000),
        projection=_choice("projection", o["projection"], _PROJECTIONS),
        azimuth=_num("azimuth", o["azimuth"]),
        elevation=_num("elevation", o["elevation"], lambda x: -90 < x < 90, "a number in (-90, 90)"),
        zoom=_num("zoom", o["zoom"], lambda x: 0 < x <= 1000, "a number in (0, 1000]"),
        fov=_num("fov", o["fov"], lambda x: 0 < x < 180, "a number in (0, 180)"),
        rotate=_num("rotate", o["rotate"], lambda x: -360 <= x <= 360, "a number in [-360, 360]"),
        step=None if o["step"] is None else _num("step", o["step"], lambda x: x > 0, "a number > 0"),
        tf=_tf_spec(o["tf"]),
        range=rng,
        shading=_flag("shading", o["shading"]),
        skip=_flag("skip", o["skip"]),
        opacity_threshold=_num(
            "opacity_threshold", o["opacity_threshold"], lambda x: 0 < x <= 1, "a number in (0, 1]"
        ),
        traversal=_choice("traversal", o["traversal"], _TRAVERSALS),
        fetch_ahead=_choice("fetch_ahead", o["fetch_ahead"], _FETCH_AHEAD),
        cache=_int("cache", o["cache"], 1, 16777216),
        stripe=0 if o["stripe"] == "auto" else _int("stripe", o["stripe"], 1, 65536),
        frames_per_phase=fpp,
        progress=progress,
        stats=_flag("stats", o["stats"]),
        light=_light(o["light"]),
        shadows=_flag("shadows", o["shadows"]),
        shadow_res=_auto_or_int("shadow_res", o["shadow_res"], 1, 1024),
        shadow_level=_auto_or_int("shadow_level", o["shadow_level"], 0, _SHADOW_LEVEL_MAX),
    )


def _light(v):
    """None (the headlight) or (azimuth, elevation) in degrees."""
    if v is None:
        return None
    try:
        az, el = v
    except (TypeError, ValueError):
        raise _bad(f"light: {v!r} is not (azimuth, elevation) or None") from None
    return (
        _num("light", az),
        _num("light", el, lambda x: -90 <= x <= 90, "an elevation in [-90, 90]"),
    )


def _auto_or_int(name, v, lo, hi):
    if isinstance(v, str):
        if v != "auto":
            raise _bad(f"{name}: {v!r} is not 'auto' or an integer in [{lo}, {hi}]")
        return v
    return _int(name, v, lo, hi)


def _level(v):
    """A resolution level: 'auto' or an int in [0, 31]."""
    if isinstance(v, str) and v == "auto":
        return v
    if isinstance(v, bool) or not isinstance(v, (int, np.integer)):
        raise _bad(f"level: {v!r} is not 'auto' or an integer in [0, 31]")
    if not 0 <= int(v) <= 31:
        raise _range(f"level: {int(v)} is not 'auto' or an integer in [0, 31]")
    return int(v)


def _split(options, where):
    """Split keywords into open-time and view options, refusing unknown ones."""
    opened, view = {}, {}
    for k, v in options.items():
        if k in _OPEN_OPTIONS:
            opened[k] = v
        elif k in _VIEW_DEFAULTS:
            view[k] = v
        else:
            raise TypeError(f"{where}() got an unexpected keyword argument '{k}'")
    return opened, view


# ---------------------------------------------------------------------------
# Volumes


def _check_array(a):
    """A numpy view of an array-like volume, checked: 3-D, a known dtype, not
    byte-swapped. No copy is made here."""
    a = np.asarray(a)
    if a.ndim != 3:
        raise _bad(f"a volume array has 3 dimensions (z, y, x), not {a.ndim} (shape {a.shape})")
    if a.dtype.byteorder == ">" or (a.dtype.byteorder == "=" and sys.byteorder == "big"):
        if sys.byteorder == "little":
            raise _bad(
                f"big-endian arrays ({a.dtype.str}) are refused: convert with "
                "a.astype(a.dtype.newbyteorder('='))"
            )
    if a.dtype.byteorder == "<" and sys.byteorder == "big":
        raise _bad(f"little-endian arrays ({a.dtype.str}) are refused on this big-endian machine")
    if a.dtype.name not in DTYPES:
        raise _fail(
            -10,
            f"voxel type {a.dtype.name} is not one of {', '.join(DTYPES)}: convert with "
            "a.astype(np.float32) (or another of them)",
        )
    if 0 in a.shape:
        raise _range(f"a volume array needs at least one voxel per axis (shape {a.shape})")
    return a


def _source(volume, opened):
    """(source for _Renderer, default provider) for a volume argument."""
    if isinstance(volume, Store):
        return volume.path, "disk"
    if isinstance(volume, (str, bytes, os.PathLike)):
        return os.fsdecode(volume), "shm"
    return _check_array(volume), "shm"


def _open_kwargs(source, default_provider, opened):
    provider = opened.get("provider")
    if provider is None:
        provider = default_provider
    names = [p[0] for p in _rf.providers()]
    if provider == "mpi":
        raise _bad(
            "provider='mpi' is refused: it runs one worker per MPI rank under mpirun "
            "(rf-render --provider=mpi); in Python use 'shm' (in memory) or 'disk' (a brick store)"
        )
    if not isinstance(provider, str) or provider not in names:
        raise _bad(f"provider: {provider!r} is not one of shm, disk")
    is_array = isinstance(source, np.ndarray)
    if is_array and provider != "shm":
        raise _bad(
            f"provider={provider!r} reads a file: render an array with 'shm', or build a "
            "store first with rayfront.Store.build(array, path)"
        )
    cell = opened.get("cell")
    kw = dict(
        provider=provider,
        cell=_rf.DEFAULT_CELL if cell is None else _int("cell", cell, 2, 1024),
        cell_given=cell is not None,
        workers=0 if opened.get("workers") is None else _int("workers", opened["workers"], 1, 4096),
        seed=_int("seed", opened.get("seed", 1), 0, 2**64 - 1),
        io_threads=0
        if opened.get("io_threads") is None
        else _int("io_threads", opened["io_threads"], 1, 256),
        dims=None,
        dtype=None,
        spacing=None,
    )
    if opened.get("spacing") is not None:
        kw["spacing"] = _triple("spacing", opened["spacing"])
    if is_array:
        if opened.get("dims") is not None or opened.get("dtype") is not None:
            raise _bad("dims and dtype describe a raw file; an array has its own shape and dtype")
    else:
        if opened.get("dims") is not None:
            kw["dims"] = _triple("dims", opened["dims"], positive_int=True)
        if opened.get("dtype") is not None:
            kw["dtype"] = _choice("dtype", opened["dtype"], DTYPES)
    return kw


def _stats(run, per_worker, wall_s, opts):
    """The stats dict: rf-render --stats' JSON, totals first."""
    counters = (
        "rays", "samples", "cells_needed", "fetches", "refetches", "wasted_fetches",
        "cache_hits", "decompressions", "bytes_read", "read_calls", "messages", "bytes_sent",
    )  # fmt: skip
    total = {k: sum(w[k] for w in per_worker) for k in counters}
    render_s = max(w["render_s"] for w in per_worker)
    d = {
        "provider": run["provider"],
        "traversal": opts["traversal"],
        "workers": run["workers"],
        "frames": opts["frames"],
        "phases": max(w["phases"] for w in per_worker),
        "cache_cells": opts["cache"],
        "cell": run["cell"],
        "cells_total": run["cells_total"],
        "level": run["level"],
        "width": opts["width"],
        "height": opts["height"],
        **total,
        "wall_s": wall_s,
        "render_s": render_s,
        "stall_s": max(w["stall_s"] for w in per_worker),
        "first_phase_s": max(w["first_phase_s"] for w in per_worker),
        "peak_cache_bytes": sum(w["peak_cache_bytes"] for w in per_worker),
        "peak_cache_bytes_max": max(w["peak_cache_bytes"] for w in per_worker),
        "samples_per_s": total["samples"] / render_s if render_s > 0 else 0.0,
        "skipped_cells": sum(w["skipped_cells"] for w in per_worker),
        "block_masks": sum(w["block_masks"] for w in per_worker),
    }
    lights = [w["light"] for w in per_worker if "light" in w]
    if lights:  # the light sweep's own counters, as rf-render's "light"
        light = {k: sum(l[k] for l in lights) for k in
                 ("rays", "samples", "cells_needed", "fetches", "refetches")}  # fmt: skip
        light["light_s"] = max(l["light_s"] for l in lights)
        light["shadow_res"] = opts["shadow_res"] or _SHADOW_RES
        light["level"] = opts["shadow_level"]
        d["light"] = light
    pw = []
    for w in per_worker:
        e = dict(w)
        e["samples_per_s"] = w["samples"] / w["render_s"] if w["render_s"] > 0 else 0.0
        pw.append(e)
    d["per_worker"] = pw
    return d


# ---------------------------------------------------------------------------
# The renderer


class Renderer:
    """A volume opened once, its providers kept open, any number of renders.

    ``Renderer(volume, **options)``: ``volume`` is a numpy array indexed
    ``[z, y, x]`` (C order: x fastest) of uint8, uint16, int16 or float32, a
    path any reader opens (NRRD, NIfTI-1, MetaImage, a brick store, raw with
    ``dims=`` and ``dtype=``), or a :class:`Store` (rendered out of core by
    the ``disk`` provider).

    These options are fixed for the renderer's life: ``provider`` ('shm' for
    arrays and paths, 'disk' for a Store), ``cell`` (32; a store's own edge),
    ``workers`` (the online cores), ``seed`` (1), ``io_threads`` (disk: 2),
    ``spacing`` ((sx, sy, sz), x first although the array is [z, y, x];
    1, 1, 1), and for raw files ``dims`` ((x, y, z)) and ``dtype``. Any view
    option (see :meth:`render`) given here becomes this renderer's default,
    ``level`` among them: a resolution level of a store built with levels or
    of an OME-Zarr multiscale (0, the full resolution, by default), or
    'auto'. Each level a render asks for is opened once, on first use, and
    kept; :attr:`shape`, :attr:`spacing` and :meth:`info` describe the level
    of the last render (before any, the level of the default view).

    An array is read once, here, from its own memory whatever its strides
    (Fortran order and sliced arrays are copied in the same pass; nothing is
    refused but byte-swapped arrays and other dtypes), into the engine's
    cells; it is not used afterwards. The renderer may be used from any
    thread; renders on one renderer run one at a time.
    """

    def __init__(self, volume, **options):
        opened, view = _split(options, "Renderer")
        source, default_provider = _source(volume, opened)
        kw = _open_kwargs(source, default_provider, opened)
        self._defaults = dict(_VIEW_DEFAULTS)
        self._defaults.update(view)
        vkw = _view(self._defaults)  # refuse bad defaults now, not at the first render
        self._source, self._kw = source, kw
        self._by_level = {}  # level -> _Renderer, opened on first use
        self._lock = threading.Lock()
        self._running = []  # the _Renderers rendering now
        self._cancel_pending = False
        self._levels = None
        if not isinstance(source, np.ndarray):
            self._levels = _rf.input_levels(source, kw["dims"], kw["dtype"], kw["spacing"])
        self._r = self._open_level(self._pick_level(_level(self._defaults["level"]), vkw))
        self._run = self._r.info()

    def _pick_level(self, level, vkw):
        """The level a render uses: checked against the input's levels, or
        picked for the view ('auto': the coarsest whose voxel is no larger than
        a pixel, rf_level_pick)."""
        n = 1 if self._levels is None else len(self._levels)
        if level == "auto":
            if n == 1:
                return 0
            (d0, s0) = self._levels[0]
            extent = tuple(d * s for d, s in zip(d0, s0))
            return _rf.level_pick(
                vkw["projection"], vkw["zoom"], vkw["fov"], vkw["width"], vkw["height"],
                extent, [sp for _, sp in self._levels],
            )  # fmt: skip
        if level >= n:
            where = "an array" if isinstance(self._source, np.ndarray) else self._source
            if n == 1:
                raise _range(
                    f"level: {level}: {where} has one resolution level (a store built with "
                    "levels, or an OME-Zarr multiscale, has more)"
                )
            raise _range(f"level: {level}: {where} has {n} levels (0..{n - 1})")
        return level

    def _open_level(self, level):
        with self._lock:
            r = self._by_level.get(level)
        if r is None:
            r = _rf._Renderer(self._source, level=level, **self._kw)
            with self._lock:
                r = self._by_level.setdefault(level, r)
        return r

    def _shadow_light(self, kw, run, level):
        """Resolve shadow_level and shadow_res 'auto' as rf-render does: the
        light from the first level at most 512 voxels a side
        (rf_shadow_level_for), no coarser than the provider serves (disk: the
        store's levels below the one rendered; shm makes any), and without a
        shadow_res a grid 4 x 2^L voxels apart for the L the size asks for."""
        want = _rf.shadow_level_for(tuple(run["dims"]))
        if run["provider"] == "disk":
            cap = (1 if self._levels is None else len(self._levels)) - 1 - level
        else:
            cap = _SHADOW_LEVEL_MAX
        if kw["shadow_res"] == "auto":
            kw["shadow_res"] = _SHADOW_RES << want if kw["shadow_level"] == "auto" else 0
        if kw["shadow_level"] == "auto":
            L = min(want, max(cap, 0)) if kw["shadows"] else 0
            R = kw["shadow_res"] or _SHADOW_RES
            while L > 0 and R % (1 << L):
                L -= 1
            kw["shadow_level"] = L
        elif not kw["shadows"] and kw["shadow_level"] > 0:
            raise _bad(f"shadow_level: {kw['shadow_level']}: only with shadows=True")

    # -- properties

    @property
    def shape(self) -> tuple[int, int, int]:
        """The volume's shape as an array's, (z, y, x)."""
        x, y, z = self._run["dims"]
        return (z, y, x)

    @property
    def spacing(self) -> tuple[float, float, float]:
        """World units per voxel, (sx, sy, sz)."""
        return self._run["spacing"]

    @property
    def value_range(self) -> tuple[float, float]:
        """The volume's smallest and largest value (the default tf range)."""
        return self._run["value_range"]

    @property
    def provider(self) -> str:
        return self._run["provider"]

    @property
    def workers(self) -> int:
        return self._run["workers"]

    def info(self) -> dict:
        """The renderer's grid and settings: provider, workers, seed, dims
        (x, y, z), spacing, cell, ncells, cells_total, value_range."""
        return dict(self._run)

    # -- rendering

    def render(self, **options):
        """Render the volume; returns a ``uint8`` array of shape (H, W, 4),
        or (F, H, W, 4) with ``frames > 1``: RGBA, row 0 at the top, alpha
        255 (the colour is composited over black) — the PNG rf-render writes.

        Options (rf-render's names and defaults): ``size`` (256, or
        (W, H)), ``azimuth`` (30), ``elevation`` (20), ``zoom`` (1),
        ``projection`` ('parallel' | 'perspective'), ``fov`` (30), ``step``
        (see below), ``tf`` ('ramp:0.1,0.9,1', a preset name, 'file:PATH' or
        'PATH.json[#NAME]'), ``range`` ((lo, hi); default the tf's own, else
        the data's min and max), ``shading`` (False), ``frames`` (1),
        ``rotate`` (1 degree of azimuth per frame), ``frames_per_phase``
        ('auto' or an int), ``cache`` (64 cells), ``stripe`` ('auto': image height / (4 workers), 1..8 rows),
        ``traversal`` ('rayfront' | 'scanline' | 'spiral' | 'hilbert'),
        ``fetch_ahead`` ('auto' | 'always' | 'never': the ray-front requests
        non-home cells ahead of the sweep, or fetches each when it becomes
        active; 'auto' fetches on activation where the provider's fetch
        completes at once, as shm's does),
        ``skip`` (True: exact empty-space skipping), ``opacity_threshold``
        (0.99), ``level`` (the renderer's; an int, or 'auto' for the coarsest
        level whose voxel is no larger than a pixel at this view: for
        perspective at the depth of the volume's centre), ``light`` (None:
        the headlight; (azimuth, elevation) in degrees: a directional light
        fixed to the world, replacing it), ``shadows`` (False: True
        attenuates that light, by default from (-60, 45), by the
        transmittance a light sweep computes), ``shadow_res`` ('auto' or an
        int: the light grid's node spacing in voxels, 1..1024) and
        ``shadow_level`` ('auto' or 0..10: the shadows from the volume 2^L
        times coarser; 'auto' is rf-render's rule, 0 up to 512 voxels a
        side). The default
        ``step`` is half the smallest voxel spacing of the level rendered
        (0.5 for spacing 1); a given step is in world units.

        ``stats=True`` returns ``(image, stats)``, stats as rf-render's
        ``--stats`` JSON. ``progress`` is called as ``progress(done, total)``
        from this thread about every 25 ms while the render runs, and once at
        the end with ``done == total``; an exception it raises cancels the
        render and propagates. Ctrl-C cancels the render and raises
        ``KeyboardInterrupt``; :meth:`cancel` from another thread makes it
        raise :class:`Cancelled`. The GIL is released while the render runs.
        """
        opened, view = _split(options, "render")
        if opened:
            k = next(iter(opened))
            raise _bad(f"{k} is fixed when the Renderer is made: make another Renderer for it")
        merged = dict(self._defaults)
        merged.update(view)
        kw = _view(merged)
        level = self._pick_level(_level(merged["level"]), kw)
        r = self._open_level(level)
        run = r.info()
        if kw["step"] is None:
            kw["step"] = 0.5 * min(run["spacing"])
        self._shadow_light(kw, run, level)
        with self._lock:
            self._r, self._run = r, run
            self._running.append(r)
            pending, self._cancel_pending = self._cancel_pending, False
        if pending:
            r.cancel()  # a cancel made while no render ran: this render's
        t0 = time.perf_counter()
        try:
            buf, per_worker = r.render(**kw)
        finally:
            with self._lock:
                self._running.remove(r)
        wall_s = time.perf_counter() - t0
        shape = (kw["height"], kw["width"], 4)
        if kw["frames"] > 1:
            shape = (kw["frames"],) + shape
        img = np.frombuffer(buf, dtype=np.uint8).reshape(shape)
        if kw["stats"]:
            return img, _stats(run, per_worker, wall_s, kw)
        return img

    def cancel(self) -> None:
        """Stop the render in progress (from any thread): it raises
        :class:`Cancelled`. A cancel is never lost: made while no render
        runs (before one starts, or too late for the last to stop), it
        cancels the next render, which raises :class:`Cancelled` at once.
        The render that raises consumes it; the renderer stays usable."""
        with self._lock:
            running = list(self._running)
            if not running:
                self._cancel_pending = True
        for r in running:
            r.cancel()

    def close(self) -> None:
        """Free the cells and close the providers (waits for a render in
        progress). Later renders raise :class:`ArgumentError`."""
        with self._lock:
            rs = list(self._by_level.values())
        for r in rs:
            r.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False

    def __repr__(self):
        z, y, x = self.shape
        return (
            f"<rayfront.Renderer {x}x{y}x{z} provider={self.provider!r} "
            f"workers={self.workers} cell={self._run['cell']} level={self._run['level']}>"
        )


def render(volume, **options):
    """Render a volume once: ``Renderer(volume, ...).render(...)``.

    Takes every option of :class:`Renderer` and :meth:`Renderer.render`
    (rf-render's names and defaults) and returns a ``uint8`` array of shape
    (H, W, 4), or (F, H, W, 4) with ``frames > 1``; with ``stats=True``
    ``(image, stats)``, where ``stats["wall_s"]`` includes opening the
    volume.
    """
    opened, view = _split(options, "render")
    t0 = time.perf_counter()
    # the view as the renderer's defaults: it opens the level this render uses, only
    with Renderer(volume, **opened, **view) as r:
        out = r.render()
    if isinstance(out, tuple):
        out[1]["wall_s"] = time.perf_counter() - t0
    return out


# ---------------------------------------------------------------------------
# Brick stores


class Store:
    """A brick store (.rfb): a volume cut into zstd-compressed cells on disk,
    every byte under a checksum. ``Store(path)`` opens it and checks its
    header and index (raising :class:`NotFoundError`, :class:`FormatError`,
    :class:`CorruptError`). Rendering a Store uses the out-of-core ``disk``
    provider; ``os.fspath(store)`` is its path.
    """

    def __init__(self, path):
        self.path = os.fsdecode(os.fspath(path))
        self._info = _rf.store_info(self.path)

    def info(self) -> dict:
        """What ``rf-brick info`` prints: version, dims (x, y, z), spacing,
        dtype, cell, ghost, zstd_level, cells_total, ncells, file_bytes,
        compressed_bytes, raw_bytes, max_frame_bytes, constant_cells,
        zero_cells, value_range (all of level 0), and ``levels``: one dict
        per resolution level (level, dims, spacing, ncells, cells,
        compressed_bytes, raw_bytes)."""
        d = dict(self._info)
        d["levels"] = [dict(e) for e in self._info["levels"]]
        return d

    @property
    def levels(self) -> int:
        """The number of resolution levels, level 0 included."""
        return len(self._info["levels"])

    @property
    def shape(self) -> tuple[int, int, int]:
        """The volume's shape as an array's, (z, y, x)."""
        x, y, z = self._info["dims"]
        return (z, y, x)

    def verify(self, *, raise_errors: bool = True) -> dict:
        """Check every cell of every level: checksum, decompression, size,
        value range, every ghost voxel against its owner, and that each
        coarser level is the 2x2x2 mean of the one above.

        Returns ``{"ok", "cells", "bad", "bad_cells", "message"}`` where
        ``bad_cells`` lists ``(cell, status_name, line)`` (at most 1000 per
        level; a coarser level's lines start "level N: "). If a cell is bad
        and ``raise_errors`` is true, raises the first bad cell's error
        (:class:`CorruptError` for a checksum) with the report as its
        ``report`` attribute.
        """
        code, cells, bad, bad_cells, line = 0, 0, 0, [], ""
        above_ok = False
        for lv in range(self.levels):
            c, n, b, bc, ln = _rf.store_verify(self.path, lv, above_ok)
            above_ok = c == 0
            pre = f"level {lv}: " if lv else ""
            cells += n
            bad += b
            bad_cells += [(cell, st, pre + t) for cell, st, t in bc]
            if c and not code:
                code, line = c, pre + ln
        levels = self.levels
        report = {
            "ok": code == 0,
            "cells": cells,
            "bad": bad,
            "bad_cells": bad_cells,
            "message": line
            if code
            else f"header, index and {cells} cells in {levels} level{'s' if levels > 1 else ''}: "
            "all checksums hold",
        }
        if code and raise_errors:
            e = _fail(code, f"{self.path}: {bad} of {cells} cells are bad; first: {line}")
            e.report = report
            raise e
        return report

    @classmethod
    def build(
        cls,
        source,
        path,
        *,
        cell: int = 16,
        levels=1,
        zstd_level: int = 3,
        threads: int = 0,
        level: int = 0,
        spacing=None,
        dims=None,
        dtype=None,
    ) -> "Store":
        """Build a store at ``path`` from an array ([z, y, x], as for
        :class:`Renderer`) or from a volume file, like ``rf-brick build``:
        ``cell`` (16) the cell edge, ``levels`` (1) the resolution levels to
        write, level 0 included (an int up to 32, or 'auto': down to where
        the largest axis fits one cell; each level halves every axis, the
        2x2x2 mean), ``zstd_level`` (3) the compression level, ``threads``
        (0: one per core) compression threads, ``level`` (0) the resolution
        level of a store or OME-Zarr source to read. ``spacing``
        ((sx, sy, sz)) for an array or a raw file, ``dims``/``dtype`` for a
        raw file. A C-contiguous array is compressed straight from its own
        memory; other layouts are copied a few planes at a time; the coarser
        levels are made on the way, two planes into one. The file appears
        only when complete. Returns the new :class:`Store`.
        """
        cell = _int("cell", cell, 2, 1024)
        if isinstance(levels, str) and levels == "auto":
            nlev = -1
        elif isinstance(levels, bool) or not isinstance(levels, (int, np.integer)):
            raise _bad(f"levels: {levels!r} is not 'auto' or an integer in [1, 32]")
        elif not 1 <= int(levels) <= 32:
            raise _range(f"levels: {int(levels)} is not 'auto' or an integer in [1, 32]")
        else:
            nlev = int(levels)
        zstd_level = _int("zstd_level", zstd_level, -131072, 22)
        threads = _int("threads", threads, 0, 256)
        level = _int("level", level, 0, 31)
        sp = None if spacing is None else _triple("spacing", spacing)
        out = os.fsdecode(os.fspath(path))
        if isinstance(source, Store):
            source = source.path
        if isinstance(source, (str, bytes, os.PathLike)):
            d = None if dims is None else _triple("dims", dims, positive_int=True)
            t = None if dtype is None else _choice("dtype", dtype, DTYPES)
            src = os.fsdecode(source)
            if level > 0 and _rf.input_levels(src, d, t, sp) is None:
                raise _range(
                    f"level: {level}: {src} has one resolution level (the zstd level is "
                    "zstd_level=)"
                )
            _rf.store_build(out, src, cell, zstd_level, threads, d, t, sp, nlev, level)
        else:
            if dims is not None or dtype is not None:
                raise _bad("dims and dtype describe a raw file; an array has its own")
            if level > 0:
                raise _range(f"level: {level}: an array has one resolution level (the zstd level is zstd_level=)")
            a = _check_array(source)
            _rf.store_build(out, a, cell, zstd_level, threads, None, None, sp, nlev, 0)
        return cls(out)

    def __fspath__(self) -> str:
        return self.path

    def __repr__(self):
        i = self._info
        x, y, z = i["dims"]
        return (
            f"<rayfront.Store {self.path!r} {x}x{y}x{z} {i['dtype']} cell={i['cell']} "
            f"levels={self.levels}>"
        )


# ---------------------------------------------------------------------------
# Helpers


def presets() -> dict[str, str]:
    """The named transfer functions: {name: description}. A name is a
    ``tf=`` value; presets map the range [0, 255] unless ``range`` is given."""
    return dict(_rf.presets())


def dataset(name: str, size=128) -> np.ndarray:
    """One of rf-gen's data sets ('head', 'spheres', 'transparent') as a
    uint8 array indexed [z, y, x]; ``size`` is N or (x, y, z). Exactly the
    voxels ``rf-gen NAME --size=...`` writes."""
    if isinstance(size, (tuple, list)):
        x, y, z = _triple("size", size, positive_int=True)
    else:
        x = y = z = _int("size", size, 1, 2**31 - 1)
    buf = _rf.dataset(_choice("name", name, ("transparent", "head", "spheres")), x, y, z)
    return np.frombuffer(buf, dtype=np.uint8).reshape(z, y, x)


def read_volume(path, *, dims=None, dtype=None, spacing=None):
    """Read a volume file (any format the renderer opens) into a numpy array
    indexed [z, y, x] of its own type. Returns ``(array, spacing)`` with
    spacing as (sx, sy, sz). ``dims``/``dtype``/``spacing`` describe a raw
    file."""
    d = None if dims is None else _triple("dims", dims, positive_int=True)
    t = None if dtype is None else _choice("dtype", dtype, DTYPES)
    sp = None if spacing is None else _triple("spacing", spacing)
    buf, (x, y, z), name, spacing = _rf.read_volume(os.fsdecode(os.fspath(path)), d, t, sp)
    return np.frombuffer(buf, dtype=np.dtype(name)).reshape(z, y, x), spacing
