"""Threads: the GIL is released while a render runs, renders run from other
threads at once, cancel() from any thread, Ctrl-C, progress callbacks."""

import os
import subprocess
import sys
import textwrap
import threading
import time

import numpy as np
import pytest

import rayfront

LONG = dict(size=256, step=0.1, frames=100)  # tens of seconds unless cancelled


@pytest.fixture(scope="module")
def slow():
    return rayfront.Renderer(rayfront.dataset("transparent", 64), tf="transparent", workers=2)


def start_long(renderer, **extra):
    """Start a long render on a thread; returns (thread, started event, box)."""
    started, box = threading.Event(), {}

    def progress(done, total):
        started.set()

    def run():
        try:
            box["image"] = renderer.render(progress=progress, **LONG, **extra)
        except BaseException as e:  # noqa: BLE001 - the test inspects it
            box["error"] = e

    t = threading.Thread(target=run)
    t.start()
    assert started.wait(30), "the long render did not start"
    return t, box


def test_render_from_another_thread_while_one_runs(slow, head):
    other = rayfront.Renderer(head, tf="head", size=(40, 30), workers=1)
    want = other.render()
    t, box = start_long(slow)
    try:
        # the GIL is free: this thread runs Python while the render runs
        n, t0 = 0, time.perf_counter()
        while time.perf_counter() - t0 < 0.2:
            n += 1
        assert n > 10000
        # a render on another thread, on another renderer, while the long one runs
        got = {}
        b = threading.Thread(target=lambda: got.setdefault("img", other.render()))
        b.start()
        b.join(30)
        assert np.array_equal(got["img"], want)
        # and a one-shot render right here
        assert np.array_equal(rayfront.render(head, tf="head", size=(40, 30), workers=1), want)
        assert t.is_alive(), "the long render is still running"
    finally:
        slow.cancel()
        t.join(60)
    assert isinstance(box.get("error"), rayfront.Cancelled)
    assert box["error"].status == "RF_EABORT"


def test_same_renderer_from_two_threads_waits_its_turn(slow):
    small = dict(size=(24, 16), step=0.5)
    want = slow.render(**small)
    t, box = start_long(slow)
    got = {}
    b = threading.Thread(target=lambda: got.setdefault("img", slow.render(**small)))
    b.start()
    time.sleep(0.1)
    assert b.is_alive() and "img" not in got  # waiting for the long render
    slow.cancel()
    t.join(60)
    b.join(60)
    assert isinstance(box.get("error"), rayfront.Cancelled)
    assert np.array_equal(got["img"], want)  # the cancel stopped only the render it met


def test_cancel_is_quick_and_renderer_usable(slow):
    t, box = start_long(slow)
    t0 = time.perf_counter()
    slow.cancel()
    t.join(60)
    assert time.perf_counter() - t0 < 5
    assert isinstance(box.get("error"), rayfront.Cancelled)
    assert slow.render(size=8).shape == (8, 8, 4)


def test_progress_reports(head):
    calls = []
    img = rayfront.render(head, size=64, frames=3, progress=lambda d, t: calls.append((d, t)))
    assert img.shape == (3, 64, 64, 4)
    assert calls, "called at least at the end"
    assert calls[-1][0] == calls[-1][1] > 0
    assert all(a[0] <= b[0] for a, b in zip(calls, calls[1:]))
    assert all(d <= t for d, t in calls)


def test_progress_exception_cancels_and_propagates(slow):
    def boom(done, total):
        raise RuntimeError("stop here")

    t0 = time.perf_counter()
    with pytest.raises(RuntimeError, match="stop here"):
        slow.render(progress=boom, **LONG)
    assert time.perf_counter() - t0 < 10
    assert slow.render(size=8).shape == (8, 8, 4)


def test_progress_cannot_reenter(slow):
    def again(done, total):
        slow.render(size=4)

    with pytest.raises(rayfront.ArgumentError, match="own progress"):
        slow.render(progress=again, size=64, step=0.1)


def test_ctrl_c_interrupts_cleanly():
    script = textwrap.dedent(
        """
        import os, signal, threading, time
        import rayfront
        # Python's own Ctrl-C handler, whatever this process inherited (a
        # shell's background job starts with SIGINT ignored).
        signal.signal(signal.SIGINT, signal.default_int_handler)
        r = rayfront.Renderer(rayfront.dataset("transparent", 64), tf="transparent", workers=2)
        threading.Timer(0.5, lambda: os.kill(os.getpid(), signal.SIGINT)).start()
        t0 = time.perf_counter()
        try:
            r.render(size=256, step=0.1, frames=100)
            print("not interrupted")
        except KeyboardInterrupt:
            print("interrupted after %.2f s" % (time.perf_counter() - t0))
        print("then", r.render(size=16).shape)
        """
    )
    p = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    lines = p.stdout.splitlines()
    assert lines[0].startswith("interrupted after"), p.stdout
    assert float(lines[0].split()[2]) < 5
    assert lines[1] == "then (16, 16, 4)"
