"""Shared fixtures: the built rf-render / rf-gen / rf-brick, a PNG reader, and
a small volume of every dtype.

The tools are found through $RAYFRONT_TOOLS (a directory holding rf-render,
e.g. BUILD/tools), else in build*/tools of the checkout. Tests that compare
with them are skipped when they are absent, unless $RAYFRONT_REQUIRE_TOOLS=1
(CI), which makes their absence a failure.
"""

import glob
import os
import struct
import subprocess
import zlib

import numpy as np
import pytest

import rayfront

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def _tools_dir():
    env = os.environ.get("RAYFRONT_TOOLS")
    if env:
        return env if os.path.isfile(os.path.join(env, "rf-render")) else None
    for d in sorted(glob.glob(os.path.join(ROOT, "build*", "tools"))):
        if os.access(os.path.join(d, "rf-render"), os.X_OK):
            return d
    return None


@pytest.fixture(scope="session")
def tools():
    d = _tools_dir()
    if d is None:
        msg = "rf-render not built (set RAYFRONT_TOOLS=BUILD/tools)"
        if os.environ.get("RAYFRONT_REQUIRE_TOOLS") == "1":
            pytest.fail(msg)
        pytest.skip(msg)
    return d


def run_tool(tools, name, *args):
    p = subprocess.run([os.path.join(tools, name), *map(str, args)], capture_output=True, text=True)
    if p.returncode != 0:
        raise AssertionError(f"{name} {' '.join(map(str, args))}: exit {p.returncode}: {p.stderr}")
    return p.stdout


def _paeth(a, b, c):
    p = a + b - c
    pa, pb, pc = abs(p - a), abs(p - b), abs(p - c)
    if pa <= pb and pa <= pc:
        return a
    return b if pb <= pc else c


def read_png(path):
    """An 8-bit RGBA PNG (what rf-render writes) as a (H, W, 4) uint8 array:
    the chunks, zlib and the five row filters, nothing more."""
    with open(path, "rb") as f:
        data = f.read()
    assert data[:8] == b"\x89PNG\r\n\x1a\n", path
    pos, idat, w = 8, b"", None
    while pos < len(data):
        (n,) = struct.unpack(">I", data[pos : pos + 4])
        kind, body = data[pos + 4 : pos + 8], data[pos + 8 : pos + 8 + n]
        pos += 12 + n
        if kind == b"IHDR":
            w, h, depth, colour, _, _, interlace = struct.unpack(">IIBBBBB", body)
            assert (depth, colour, interlace) == (8, 6, 0), "8-bit RGBA, not interlaced"
        elif kind == b"IDAT":
            idat += body
        elif kind == b"IEND":
            break
    raw = zlib.decompress(idat)
    stride, bpp = w * 4, 4
    out = bytearray(h * stride)
    prev = bytearray(stride)
    for y in range(h):
        ftype = raw[y * (stride + 1)]
        line = bytearray(raw[y * (stride + 1) + 1 : (y + 1) * (stride + 1)])
        for i in range(stride):
            a = line[i - bpp] if i >= bpp else 0
            b = prev[i]
            c = prev[i - bpp] if i >= bpp else 0
            if ftype == 1:
                line[i] = (line[i] + a) & 255
            elif ftype == 2:
                line[i] = (line[i] + b) & 255
            elif ftype == 3:
                line[i] = (line[i] + ((a + b) >> 1)) & 255
            elif ftype == 4:
                line[i] = (line[i] + _paeth(a, b, c)) & 255
            else:
                assert ftype == 0, f"filter {ftype}"
        out[y * stride : (y + 1) * stride] = line
        prev = line
    return np.frombuffer(bytes(out), dtype=np.uint8).reshape(h, w, 4)


def make_volume(dtype, shape=(20, 24, 28)):
    """A small smooth volume of dtype, indexed [z, y, x], with a range that
    uses the type (negative values for int16)."""
    z, y, x = np.meshgrid(*(np.linspace(-1, 1, n) for n in shape), indexing="ij")
    r = np.sqrt(x * x + 1.3 * y * y + 0.8 * z * z)
    blob = np.clip(1.2 - r, 0, 1) + 0.3 * np.sin(5 * x) * np.cos(4 * z) * (r < 1)
    blob = np.clip(blob, 0, 1.3) / 1.3
    if dtype == np.uint8:
        return (blob * 255).round().astype(np.uint8)
    if dtype == np.uint16:
        return (blob * 60000).round().astype(np.uint16)
    if dtype == np.int16:
        return (blob * 60000 - 30000).round().astype(np.int16)
    return (blob * 3.5 - 1.0).astype(np.float32)


DTYPES = [np.uint8, np.uint16, np.int16, np.float32]


@pytest.fixture(params=DTYPES, ids=[np.dtype(t).name for t in DTYPES])
def volume(request):
    return make_volume(request.param)


@pytest.fixture(scope="session")
def head():
    return rayfront.dataset("head", 48)
