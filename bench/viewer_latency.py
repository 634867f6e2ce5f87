#!/usr/bin/env python3
"""rf-view's frame latency as the page sees it: a turn by a few degrees per
frame, at the drag size and at the full size, over GET /render.png on
127.0.0.1, with the counters of each frame (X-RF-Stats) and rf-view's peak
RSS.

usage: viewer_latency.py RF_VIEW VOLUME [--size=N] [--drag-size=N] [--frames=N]
                         [--turn=DEG] [-- RF-VIEW OPTIONS...]
"""
import argparse
import http.client
import json
import select
import signal
import statistics
import subprocess
import sys
import time
import urllib.parse


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument('rf_view')
    ap.add_argument('volume')
    ap.add_argument('--size', type=int, default=256)
    ap.add_argument('--drag-size', type=int, default=0, help='0: size / 2')
    ap.add_argument('--frames', type=int, default=10)
    ap.add_argument('--turn', type=float, default=2.0)
    ap.add_argument('--tf', default='head')
    argv = sys.argv[1:]
    rest = argv[argv.index('--') + 1:] if '--' in argv else []
    a = ap.parse_args(argv[:argv.index('--')] if '--' in argv else argv)
    a.rest = rest
    drag = a.drag_size or max(16, a.size // 2)
    p = subprocess.Popen([a.rf_view, '--volume=' + a.volume, '--listen=127.0.0.1:0'] + a.rest,
                         stdout=subprocess.PIPE)
    t_open = time.monotonic()
    ready, _, _ = select.select([p.stdout], [], [], 3600)
    line = p.stdout.readline().decode() if ready else ''
    if 'serving' not in line:
        sys.exit('rf-view did not start: %r' % line)
    print('rf-view ready in %.1f s' % (time.monotonic() - t_open))
    url = line.split('serving ', 1)[1].strip()
    port = int(url.split(':')[2].split('/')[0])
    token = url.split('token=')[1]

    def frame(size, az):
        q = urllib.parse.urlencode({'token': token, 'size': size, 'azimuth': az, 'tf': a.tf,
                                    'client': 'bench'})
        c = http.client.HTTPConnection('127.0.0.1', port, timeout=3600)
        t0 = time.monotonic()
        c.request('GET', '/render.png?' + q)
        r = c.getresponse()
        r.read()
        dt = time.monotonic() - t0
        st = json.loads(r.getheader('X-RF-Stats') or '{}')
        c.close()
        if r.status != 200:
            sys.exit('render failed: %d' % r.status)
        return dt * 1e3, st

    first_ms, first = frame(a.size, 30)
    print('first frame (%d^2): %.0f ms, %d decompressions, %d fetches' %
          (a.size, first_ms, first.get('decompressions', 0), first.get('fetches', 0)))
    rows = {'drag': [], 'rest': []}
    az = 30.0
    for _ in range(a.frames):
        az += a.turn
        rows['drag'].append(frame(drag, az))
        rows['rest'].append(frame(a.size, az))
    for kind, size in (('drag', drag), ('rest', a.size)):
        ms = [m for m, _ in rows[kind]]
        dec = [s.get('decompressions', 0) for _, s in rows[kind]]
        fet = [s.get('fetches', 0) for _, s in rows[kind]]
        eng = [s.get('render_ms', 0) for _, s in rows[kind]]
        over = [m - s.get('render_ms', 0) for m, s in rows[kind]]
        print('%s %d^2: median %.0f ms (min %.0f, max %.0f), engine sweep median %.0f ms, '
              'the rest (tf, PNG, HTTP) median %.1f ms; per frame decompressions median %d '
              '(max %d), fetches median %d' %
              (kind, size, statistics.median(ms), min(ms), max(ms), statistics.median(eng),
               statistics.median(over), statistics.median(dec), max(dec), statistics.median(fet)))
    with open('/proc/%d/status' % p.pid) as f:
        hwm = [l for l in f if l.startswith('VmHWM')][0].split()[1]
    print('rf-view peak RSS: %.0f MiB' % (int(hwm) / 1024))
    p.send_signal(signal.SIGTERM)
    p.wait(60)


main()
