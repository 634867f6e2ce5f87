#!/usr/bin/env python3
"""rf-view's HTTP API from a test client, against 127.0.0.1 only.

usage: viewer_http.py CASE RF_VIEW RF_RENDER RF_GEN SCRATCH_DIR
CASE: bytes (PNG bytes equal to rf-render's, shm and disk), errors (400s with
their messages, 403s for token, Host and origin, 404, 405), cancel (a newer
request of the same client cancels its stale render, other clients' renders
go on; the bound on renders), stress (1000 malformed requests and 20
concurrent clients: bounded in count and time, the server still serving, no
growth in memory), levels (--level=N of a store's pyramid and --channel /
--time of an OME-Zarr, shm and disk: /info, the stats and the default step
follow them, PNG bytes equal to rf-render's with the page's command; their
refusals, each rf-render's line under rf-view's name).
"""
import hashlib
import http.client
import json
import os
import random
import select
import shlex
import shutil
import signal
import socket
import subprocess
import sys
import threading
import time
import urllib.parse

CASE, RF_VIEW, RF_RENDER, RF_GEN, SCRATCH = sys.argv[1:6]
failures = []


def check(cond, what):
    if not cond:
        failures.append(what)
        print('FAIL:', what, flush=True)


class Server:
    """rf-view on 127.0.0.1, a port it picks; stopped with SIGTERM (exit 0)."""

    def __init__(self, volume, *extra):
        self.args = [RF_VIEW, '--volume=' + volume, '--listen=127.0.0.1:0', '--workers=2'] + list(extra)
        self.p = subprocess.Popen(self.args, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
        ready, _, _ = select.select([self.p.stdout], [], [], 120)
        if not ready:
            self.p.kill()
            sys.exit('rf-view printed nothing in 120 s')
        line = self.p.stdout.readline().decode()
        prefix = 'rf-view: serving http://127.0.0.1:'
        if not line.startswith(prefix):
            err = self.p.stderr.read().decode() if self.p.poll() is not None else ''
            sys.exit('unexpected first line %r %s' % (line, err))
        rest = line[len(prefix):].strip()
        port, _, query = rest.partition('/?token=')
        self.port = int(port)
        self.token = query
        self.host = '127.0.0.1:%d' % self.port

    def get(self, path, params=None, headers=None, token=True, timeout=120):
        q = dict(params or {})
        if token:
            q['token'] = self.token
        url = path + ('?' + urllib.parse.urlencode(q, quote_via=urllib.parse.quote) if q else '')
        c = http.client.HTTPConnection('127.0.0.1', self.port, timeout=timeout)
        c.request('GET', url, headers=headers or {})
        r = c.getresponse()
        body = r.read()
        hdrs = dict(r.getheaders())
        c.close()
        return r.status, body, hdrs

    def raw(self, data, timeout=10, read=True):
        s = socket.create_connection(('127.0.0.1', self.port), timeout=timeout)
        try:
            s.sendall(data)
            if not read:
                return b''
            s.shutdown(socket.SHUT_WR)
            out = b''
            while True:
                b = s.recv(65536)
                if not b:
                    break
                out += b
            return out
        finally:
            s.close()

    def info(self):
        st, body, _ = self.get('/info')
        assert st == 200, (st, body)
        return json.loads(body)

    def rss_kib(self):
        with open('/proc/%d/status' % self.p.pid) as f:
            for line in f:
                if line.startswith('VmRSS:'):
                    return int(line.split()[1])
        return 0

    def sanitized(self):
        with open('/proc/%d/maps' % self.p.pid) as f:
            m = f.read()
        return 'libasan' in m or 'libtsan' in m

    def stop(self):
        self.p.send_signal(signal.SIGTERM)
        try:
            rc = self.p.wait(60)
        except subprocess.TimeoutExpired:
            self.p.kill()
            rc = 'hung'
        err = self.p.stderr.read().decode()
        check(rc == 0, 'rf-view exits 0 after SIGTERM (got %r): %s' % (rc, err[-2000:]))


def scratch():
    d = os.path.join(SCRATCH, CASE)
    shutil.rmtree(d, ignore_errors=True)
    os.makedirs(d)
    return d


def make_volumes(d, size=48):
    nrrd = os.path.join(d, 'head.nrrd')
    rfb = os.path.join(d, 'head.rfb')
    subprocess.run([RF_GEN, 'head', '--size=%d' % size, '-o', nrrd], check=True, stdout=subprocess.DEVNULL)
    subprocess.run([RF_GEN, 'head', '--size=%d' % size, '--cell=16', '-o', rfb], check=True,
                   stdout=subprocess.DEVNULL)
    return nrrd, rfb


def cli_words(params):
    words = []
    for k, v in params.items():
        if k in ('shading', 'no-skip', 'shadows'):
            if v == '1':
                words.append('--' + k)
        else:
            words.append('--%s=%s' % (k, v))
    return words


def rf_render_png(command, params, out):
    words = shlex.split(command)
    assert words[0] == 'rf-render'
    subprocess.run([RF_RENDER] + words[1:] + cli_words(params) + ['--output=' + out, '--quiet'],
                   check=True)
    with open(out, 'rb') as f:
        return f.read()


SETTINGS = [
    {},
    {'tf': 'head', 'shading': '1'},
    {'projection': 'perspective', 'fov': '40', 'azimuth': '123.5', 'elevation': '-30',
     'zoom': '1.7', 'size': '100x60'},
    {'tf': 'ramp:0.2,0.7,0.5', 'range': '10,200', 'step': '0.25', 'opacity-threshold': '0.9',
     'no-skip': '1', 'shading': '0'},
    {'traversal': 'scanline', 'stripe': '3', 'tf': 'spheres', 'size': '77'},
    {'tf': 'head', 'shading': '1', 'shadows': '1'},
    {'tf': 'head', 'shading': '1', 'light': '30,40', 'shadows': '1', 'shadow-res': '3',
     'azimuth': '180', 'elevation': '89'},
    {'light': '-90,0', 'shadows': '0', 'size': '61x47'},
]
# shm computes any level; the test's store has one, so these run under shm only
LEVEL_SETTINGS = [
    {'tf': 'head', 'shading': '1', 'shadows': '1', 'shadow-level': '1'},
    {'tf': 'head', 'shadows': '1', 'shadow-level': '2', 'shadow-res': '8', 'azimuth': '90'},
]


def case_bytes():
    d = scratch()
    nrrd, rfb = make_volumes(d)
    for vol, extra in ((nrrd, []), (rfb, ['--provider=disk', '--cache=8'])):
        s = Server(vol, *extra)
        info = s.info()
        check(info['provider'] == ('disk' if vol == rfb else 'shm'), 'provider in /info')
        for i, p in enumerate(SETTINGS + (LEVEL_SETTINGS if vol == nrrd else [])):
            st, body, h = s.get('/render.png', p)
            check(st == 200 and h.get('Content-Type') == 'image/png', 'render %r: %d %r' % (p, st, body[:200]))
            ref = rf_render_png(info['command'], p, os.path.join(d, 'ref-%d.png' % i))
            check(body == ref, '%s %r: bytes equal to rf-render (%d vs %d bytes)' %
                  (info['provider'], p, len(body), len(ref)))
            stats = json.loads(h.get('X-RF-Stats', '{}'))
            for k in ('ms', 'fetches', 'decompressions', 'level', 'cells_held'):
                check(k in stats, 'X-RF-Stats has %s' % k)
        # The same request twice: the same bytes (cells kept or not).
        _, a, ha = s.get('/render.png', SETTINGS[1])
        _, b, hb = s.get('/render.png', SETTINGS[1])
        check(a == b, 'repeat renders identical')
        da = json.loads(ha['X-RF-Stats'])['decompressions']
        db = json.loads(hb['X-RF-Stats'])['decompressions']
        check(db <= da and (vol != rfb or da > 0),
              'decompressions are per frame, not since start (%d then %d)' % (da, db))
        s.stop()
    print('bytes: %d settings x 2 providers compared' % len(SETTINGS))


BAD = [
    ({'cell': '8'}, 'fixed when rf-view starts'),
    ({'volume': '/etc/passwd'}, 'fixed when rf-view starts'),
    ({'provider': 'disk'}, 'fixed'),
    ({'workers': '1'}, 'fixed'),
    ({'cache': '2'}, 'fixed'),
    ({'seed': '3'}, 'fixed'),
    ({'output': 'x.png'}, 'not a viewer parameter'),
    ({'frames': '2'}, 'not a viewer parameter'),
    ({'wave': 'w-%d.png'}, 'not a viewer parameter'),
    ({'bogus': '1'}, "unknown parameter 'bogus'"),
    ({'size': '0'}, '--size'),
    ({'size': 'abc'}, '--size'),
    ({'size': '600'}, "viewer's limit"),
    ({'size': '100x600'}, "viewer's limit"),
    ({'azimuth': 'nan'}, '--azimuth'),
    ({'azimuth': '1e999'}, '--azimuth'),
    ({'azimuth': ''}, '--azimuth'),
    ({'elevation': '90'}, '--elevation'),
    ({'zoom': '0'}, '--zoom'),
    ({'zoom': '-1'}, '--zoom'),
    ({'fov': '180'}, '--fov'),
    ({'shading': '2'}, 'not 1 or 0'),
    ({'shading': 'yes'}, 'not 1 or 0'),
    ({'no-skip': ''}, 'not 1 or 0'),
    ({'shadows': '2'}, 'not 1 or 0'),
    ({'light': '10,91'}, '--light'),
    ({'light': '10'}, '--light'),
    ({'light': 'a,b'}, '--light'),
    ({'shadow-res': '0'}, '--shadow-res'),
    ({'shadow-res': '1025'}, '--shadow-res'),
    ({'shadow-level': '11'}, '--shadow-level'),
    ({'shadow-level': 'x'}, '--shadow-level'),
    ({'shadows': '1', 'shadow-level': '3'}, 'multiple'),
    ({'tf': 'file:/etc/passwd'}, 'never names a file'),
    ({'tf': '/tmp/x.json'}, 'never names a file'),
    ({'tf': 'ramp:0.9,0.1,1'}, '--tf'),
    ({'tf': 'ramp:a,b,c'}, '--tf'),
    ({'step': '0.0000001'}, "viewer's limit"),
    ({'step': '0'}, '--step'),
    ({'range': '5,1'}, '--range'),
    ({'range': '1'}, '--range'),
    ({'projection': 'fisheye'}, '--projection'),
    ({'traversal': 'random'}, '--traversal'),
    ({'opacity-threshold': '0'}, '--opacity-threshold'),
    ({'stripe': '0'}, '--stripe'),
    ({'client': 'a b'}, 'client'),
    ({'client': 'x' * 65}, 'client'),
    ({'tf': 'x' * 300}, 'longer than 256'),
]


def case_errors():
    d = scratch()
    nrrd, _ = make_volumes(d, 32)
    s = Server(nrrd, '--max-size=512')
    for params, want in BAD:
        st, body, _ = s.get('/render.png', params)
        text = body.decode('utf-8', 'replace')
        check(st == 400, '%r: status %d (want 400): %s' % (params, st, text))
        check(want in text, '%r: message %r lacks %r' % (params, text, want))
        check(text.endswith('\n') and text.count('\n') == 1, '%r: one line: %r' % (params, text))
    # Raw queries that urlencode would not make.
    for q, want in (('azimuth=1&azimuth=2', 'given twice'), ('shading', 'missing value'),
                    ('azimuth=1%002', 'NUL'), ('tf=%ff%fe', '--tf'), ('=3', 'empty'),
                    ('&'.join('p%d=1' % i for i in range(70)), 'unknown parameter')):
        c = http.client.HTTPConnection('127.0.0.1', s.port, timeout=30)
        c.request('GET', '/render.png?token=%s&%s' % (s.token, q))
        r = c.getresponse()
        text = r.read().decode('utf-8', 'replace')
        c.close()
        check(r.status == 400 and want in text, 'raw %r: %d %r (want 400, %r)' % (q[:40], r.status, text, want))
    # Token: query or cookie; nothing else.
    st, _, _ = s.get('/info', token=False)
    check(st == 403, 'no token: 403 (got %d)' % st)
    st, _, _ = s.get('/info', {'token': 'x' * len(s.token)}, token=False)
    check(st == 403, 'wrong token: 403 (got %d)' % st)
    st, _, _ = s.get('/info', {'token': s.token[:-1]}, token=False)
    check(st == 403, 'short token: 403 (got %d)' % st)
    cookie = 'rf_view_token_%d=%s' % (s.port, s.token)
    st, _, _ = s.get('/info', token=False, headers={'Cookie': cookie})
    check(st == 200, 'cookie token: 200 (got %d)' % st)
    st, _, _ = s.get('/info', token=False, headers={'Cookie': 'rf_view_token_%d=%s' % (s.port, 'y' * 48)})
    check(st == 403, 'wrong cookie: 403 (got %d)' % st)
    st, body, h = s.get('/')
    sc = h.get('Set-Cookie', '')
    check(st == 200 and b'<html' in body, 'page: 200')
    check(cookie in sc and 'HttpOnly' in sc and 'SameSite=Strict' in sc, 'page sets the cookie: %r' % sc)
    check("default-src 'self'" in h.get('Content-Security-Policy', ''), 'page has a CSP')
    for asset in ('/view.js', '/view.css'):
        st, _, _ = s.get(asset, token=False, headers={'Cookie': cookie})
        check(st == 200, '%s with the cookie: 200 (got %d)' % (asset, st))
    # Host and origin.
    for host, ok in (('evil.example:%d' % s.port, False), ('127.0.0.1:1', False),
                     ('127.0.0.1', False), ('localhost:%d' % s.port, True),
                     ('LOCALHOST:%d' % s.port, True), ('127.0.0.1:%d' % s.port, True),
                     ('[::1]:%d' % s.port, True), ('10.0.0.1.evil.example:%d' % s.port, False),
                     ('127.0.0.1:%dx' % s.port, False)):
        st, body, _ = s.get('/info', headers={'Host': host})
        check((st == 200) == ok and (ok or st == 403), 'Host %r: %d' % (host, st))
    out = s.raw(('GET /info?token=%s HTTP/1.0\r\n\r\n' % s.token).encode())
    check(out.startswith(b'HTTP/1.0 403') or out.startswith(b'HTTP/1.1 403'), 'no Host: 403 (%r)' % out[:40])
    st, _, _ = s.get('/info', headers={'Origin': 'http://evil.example'})
    check(st == 403, 'foreign Origin: 403 (got %d)' % st)
    st, _, _ = s.get('/info', headers={'Origin': 'http://127.0.0.1:%d' % s.port})
    check(st == 200, 'own Origin: 200 (got %d)' % st)
    st, _, _ = s.get('/info', headers={'Sec-Fetch-Site': 'cross-site'})
    check(st == 403, 'cross-site fetch: 403 (got %d)' % st)
    st, _, _ = s.get('/nope')
    check(st == 404, 'unknown path: 404 (got %d)' % st)
    c = http.client.HTTPConnection('127.0.0.1', s.port, timeout=30)
    c.request('POST', '/render.png?token=' + s.token, body=b'x=1')
    r = c.getresponse()
    r.read()
    check(r.status == 405, 'POST: 405 (got %d)' % r.status)
    c.close()
    info = s.info()
    check(info['served']['bad_requests'] >= len(BAD), 'bad requests counted')
    check(info['limits']['max_size'] == 512, 'limits in /info')
    check(s.get('/render.png', {'size': '64'})[0] == 200, 'still serving')
    s.stop()
    # rf-view's own command line.
    for args, want in ((['--listen=1.2.3:80'], '--listen'), (['--max-size=0'], '--max-size'),
                       (['--cell=1'], '--cell'), (['--output=x.png'], 'not an rf-view option'),
                       (['--tf=file:/etc/passwd'], 'never names a file'), ([], '--volume')):
        vol = [] if want == '--volume' else ['--volume=' + nrrd]
        p = subprocess.run([RF_VIEW] + vol + args, capture_output=True, timeout=30)
        err = p.stderr.decode()
        check(p.returncode == 2 and want in err and err.count('\n') == 1,
              'rf-view %r: exit %d, %r' % (args, p.returncode, err))
    p = subprocess.run([RF_VIEW, '--volume=' + os.path.join(d, 'missing.nrrd'), '--listen=127.0.0.1:0'],
                       capture_output=True, timeout=30)
    check(p.returncode == 1 and p.stderr.count(b'\n') == 1, 'missing volume: exit 1, one line')
    print('errors: %d bad parameters, token, Host, origin, methods' % len(BAD))


def write_ome_tc(path, n):
    """An OME-Zarr (v2) of axes t, c, z, y, x: 2 times, 3 channels of n^3 uint8, each
    volume a ball whose radius and value depend on (t, c)."""
    import numpy as np
    os.makedirs(os.path.join(path, '0'))
    with open(os.path.join(path, '.zgroup'), 'w') as f:
        f.write('{"zarr_format": 2}')
    axes = [{'name': 't', 'type': 'time'}, {'name': 'c', 'type': 'channel'},
            {'name': 'z'}, {'name': 'y'}, {'name': 'x'}]
    with open(os.path.join(path, '.zattrs'), 'w') as f:
        json.dump({'multiscales': [{'version': '0.4', 'axes': axes, 'datasets': [
            {'path': '0', 'coordinateTransformations': [{'type': 'scale', 'scale': [1, 1, 1, 1, 1]}]}]}]}, f)
    with open(os.path.join(path, '0', '.zarray'), 'w') as f:
        json.dump({'zarr_format': 2, 'shape': [2, 3, n, n, n], 'chunks': [1, 1, n, n, n], 'dtype': '|u1',
                   'compressor': None, 'fill_value': 0, 'order': 'C', 'filters': None}, f)
    c = (np.arange(n) + 0.5) / n - 0.5
    r = np.sqrt(c[:, None, None] ** 2 + c[None, :, None] ** 2 + c[None, None, :] ** 2)
    for t in range(2):
        for ch in range(3):
            v = np.where(r < 0.15 + 0.1 * ch + 0.05 * t, 60 + 60 * ch + 30 * t, 0).astype(np.uint8)
            v.tofile(os.path.join(path, '0', '%d.%d.0.0.0' % (t, ch)))


def refused_like_rf_render(args, rc):
    """rf-view with args exits rc with one line: rf-render's line for the same options, its
    name swapped (rf-render is run with --size=8 and an output in the scratch directory)."""
    v = subprocess.run([RF_VIEW, '--listen=127.0.0.1:0'] + args, capture_output=True, timeout=60)
    r = subprocess.run([RF_RENDER] + args + ['--size=8', '--quiet', '--output=' + os.path.join(SCRATCH, CASE, 'x.png')],
                       capture_output=True, timeout=60)
    want = r.stderr.decode().replace('rf-render: ', 'rf-view: ', 1)
    got = v.stderr.decode()
    check(v.returncode == rc and r.returncode != 0 and got == want and got.count('\n') == 1,
          'rf-view %r: exit %d %r; want exit %d %r' % (args, v.returncode, got, rc, want))
    return got


def case_levels():
    d = scratch()
    nrrd, rfb = os.path.join(d, 'head.nrrd'), os.path.join(d, 'head3.rfb')
    subprocess.run([RF_GEN, 'head', '--size=40', '-o', nrrd], check=True, stdout=subprocess.DEVNULL)
    subprocess.run([RF_GEN, 'head', '--size=40', '--cell=8', '--levels=3', '-o', rfb], check=True,
                   stdout=subprocess.DEVNULL)
    for extra in ([], ['--provider=disk', '--cache=8']):
        s = Server(rfb, '--level=1', *extra)
        info = s.info()
        lv = info['levels']
        check(len(lv) == 1 and lv[0]['level'] == 1 and lv[0]['dims'] == [20, 20, 20] and
              lv[0]['what'] == 'level 1 of the input\'s pyramid', 'levels in /info: %r' % lv)
        check(info['volume']['dims'] == [20, 20, 20] and info['volume']['spacing'] == [2.0, 2.0, 2.0],
              'the volume is level 1: %r' % info['volume'])
        check(info['defaults']['step'] == 1.0, 'the default step follows the level: %r' % info['defaults']['step'])
        words = shlex.split(info['command'])
        check('--level=1' in words, 'the command carries --level=1: %r' % info['command'])
        for i, p in enumerate(SETTINGS[:3]):
            st, body, h = s.get('/render.png', p)
            check(st == 200, 'level 1 render %r: %d %r' % (p, st, body[:200]))
            ref = rf_render_png(info['command'], p, os.path.join(d, 'lv-%d.png' % i))
            check(body == ref, '%s level 1 %r: bytes equal to rf-render (%d vs %d bytes)' %
                  (info['provider'], p, len(body), len(ref)))
            check(json.loads(h['X-RF-Stats'])['level'] == 1, 'X-RF-Stats names level 1')
        st, body, _ = s.get('/render.png', {'level': '0'})
        check(st == 400 and body == b'--level is fixed when rf-view starts; a request cannot change it\n',
              'level in a request: %d %r' % (st, body))
        s.stop()
    s = Server(rfb, '--provider=disk')
    info = s.info()
    check(info['levels'][0]['level'] == 0 and info['levels'][0]['what'] == 'full resolution' and
          info['volume']['dims'] == [40, 40, 40] and info['defaults']['step'] == 0.5 and
          '--level' not in info['command'], 'without --level: level 0 (%r)' % info['levels'])
    s.stop()
    # OME-Zarr axes t and c.
    tc = os.path.join(d, 'tc.zarr')
    write_ome_tc(tc, 24)
    s = Server(tc, '--channel=2', '--time=1')
    info = s.info()
    words = shlex.split(info['command'])
    check('--channel=2' in words and '--time=1' in words, 'the command carries the axes: %r' % info['command'])
    p = {'tf': 'ramp:0.1,0.9,0.5'}
    st, body, _ = s.get('/render.png', p)
    check(st == 200 and body == rf_render_png(info['command'], p, os.path.join(d, 'tc.png')),
          'channel 2, time 1: bytes equal to rf-render')
    s.stop()
    s = Server(tc)
    st0, body0, _ = s.get('/render.png', p)
    check(st0 == 200 and body0 != body, 'channel 0, time 0 is another image')
    s.stop()
    # Refusals.
    p = subprocess.run([RF_VIEW, '--volume=' + rfb, '--level=auto'], capture_output=True, timeout=30)
    check(p.returncode == 2 and p.stderr == b'rf-view: --level=auto: rf-view opens one level for every '
          b'view and zoom; give --level=N (rf-render --level=auto picks one per render)\n',
          '--level=auto: exit %d %r' % (p.returncode, p.stderr))
    lines = [refused_like_rf_render(['--volume=' + rfb, '--level=3'], 1),
             refused_like_rf_render(['--volume=' + nrrd, '--level=1'], 1),
             refused_like_rf_render(['--volume=' + nrrd, '--channel=1'], 1),
             refused_like_rf_render(['--volume=' + tc, '--time=2'], 1),
             refused_like_rf_render(['--volume=' + nrrd, '--series=1.2.3'], 1)]
    check(lines[0] == 'rf-view: --level=3: %s has 3 levels (0..2)\n' % rfb, 'too deep: %r' % lines[0])
    print('levels: level 1 of a 3-level store through shm and disk, an OME-Zarr channel and time, '
          '%d refusals' % (len(lines) + 1))


def case_cancel():
    d = scratch()
    nrrd, _ = make_volumes(d, 48)
    s = Server(nrrd, '--max-renders=2')
    slow = {'size': '1024', 'step': '0.02', 'no-skip': '1', 'opacity-threshold': '1', 'client': 'A'}
    results = {}

    def go(name, params):
        t0 = time.monotonic()
        st, body, _ = s.get('/render.png', params, timeout=300)
        results[name] = (st, body, time.monotonic() - t0)

    ta = threading.Thread(target=go, args=('A1', slow))
    ta_start = time.monotonic()
    ta.start()
    deadline = time.monotonic() + 30
    while s.info()['served']['renders_now'] < 1 and time.monotonic() < deadline:
        time.sleep(0.05)
    time.sleep(0.3)
    tb = threading.Thread(target=go, args=('B1', {'size': '96', 'client': 'B'}))
    tb.start()
    time.sleep(0.3)
    # The bound: A's slow render and B's make two; a third client is refused.
    st, body, _ = s.get('/render.png', {'size': '32', 'client': 'C'})
    check(st == 503 and b'busy' in body, 'third client while two render: 503 (got %d %r)' % (st, body))
    t_new = time.monotonic()
    go('A2', {'size': '64', 'client': 'A'})
    ta.join(60)
    tb.join(60)
    check(not ta.is_alive() and not tb.is_alive(), 'renders end')
    a1, b1, a2 = results.get('A1'), results.get('B1'), results.get('A2')
    check(a1 and a1[0] == 409 and b'cancelled' in a1[1], 'A1 cancelled: %r' % (a1 and a1[:2],))
    check(a1 and a1[2] - (t_new - ta_start) < 10, 'A1 ended soon after A2 came')
    check(b1 and b1[0] == 200, 'B1 (another client) not cancelled: %r' % (b1 and b1[0],))
    check(a2 and a2[0] == 200, 'A2 rendered: %r' % (a2 and a2[0],))
    check(a2 and a2[2] < 20, 'A2 did not wait for the stale render (%.1f s)' % (a2[2] if a2 else -1))
    ref = s.get('/render.png', {'size': '64'})[1]
    check(a2 and a2[1] == ref, 'A2 is the full image of its settings')
    info = s.info()
    check(info['served']['cancelled'] == 1, 'one render cancelled (%r)' % info['served'])
    check(info['served']['renders_now'] == 0, 'nothing left rendering')
    s.stop()
    print('cancel: A1 409 after %.2f s, A2 %.2f s, B1 200' % (a1[2] if a1 else -1, a2[2] if a2 else -1))


def malformed(s, rng, i):
    """One malformed request of several families; returns the reply's status line."""
    t = s.token
    kind = i % 12
    if kind == 0:
        data = bytes(rng.randrange(256) for _ in range(rng.randrange(1, 300)))
    elif kind == 1:
        data = ('GET /render.png?token=%s&size=%%zz%%%d HTTP/1.1\r\nHost: %s\r\n\r\n' % (t, i, s.host)).encode()
    elif kind == 2:
        p, _ = BAD[i % len(BAD)]
        q = urllib.parse.urlencode(dict(p, token=t))
        data = ('GET /render.png?%s HTTP/1.1\r\nHost: %s\r\nConnection: close\r\n\r\n' % (q, s.host)).encode()
    elif kind == 3:
        data = ('GET /info HTTP/1.1\r\nHost: %s\r\nX-Big: %s\r\n\r\n' % (s.host, 'a' * 40000)).encode()
    elif kind == 4:
        data = b'FOO / HTTP/1.1\r\nHost: ' + s.host.encode() + b'\r\n\r\n'
    elif kind == 5:
        data = b'GET /render.png?token=' + t.encode() + b' HTTP/1.1\r\n\r\n'  # no Host
    elif kind == 6:
        data = ('GET /render.png?token=%s&azimuth=%s HTTP/1.1\r\nHost: %s\r\n\r\n' % (t, 'x' * 20000, s.host)).encode()
    elif kind == 7:
        data = b'GET /\xff\xfe\x00?token=' + t.encode() + b' HTTP/1.1\r\nHost: ' + s.host.encode() + b'\r\n\r\n'
    elif kind == 8:
        data = ('GET /render.png?token=%s HTTP/1.1\r\nHost: %s\r\nTransfer-Encoding: chunked\r\n\r\nzz\r\n' % (t, s.host)).encode()
    elif kind == 9:
        data = ('GET /render.png?token=%s&size=64 HTTP/1.1\r\nHost: %s\r\n' % (t, s.host)).encode()  # truncated
        s.raw(data, read=False)
        return 'closed'
    elif kind == 10:
        data = ('GET /render.png?token=wrong%d HTTP/1.1\r\nHost: %s\r\n\r\n' % (i, s.host)).encode()
    else:
        data = ('GET /render.png?token=%s&%s HTTP/1.1\r\nHost: %s\r\n\r\n' %
                (t, '&'.join('k%d=%d' % (j, j) for j in range(rng.randrange(1, 200))), s.host)).encode()
    try:
        out = s.raw(data, timeout=15)
    except socket.timeout:
        return 'timeout'
    except OSError:  # reset or closed before we finished sending
        return 'reset'
    return out.split(b'\r\n', 1)[0].decode('latin-1')[:40] or 'closed'


def clients(s, n, renders, timeout):
    """n concurrent clients, each `renders` renders at distinct views."""
    out = []
    lock = threading.Lock()

    def one(k):
        for j in range(renders):
            p = {'size': '96', 'azimuth': str(10 * k + j), 'client': 'c%d' % k}
            for _ in range(400):  # busy (503): try again shortly, as the page would
                try:
                    st = s.get('/render.png', p, timeout=timeout)[0]
                except Exception as e:  # noqa: BLE001 - a failure is a result here
                    st = repr(e)
                with lock:
                    out.append(st)
                if st != 503:
                    break
                time.sleep(0.02 + 0.01 * (k % 5))

    ts = [threading.Thread(target=one, args=(k,)) for k in range(n)]
    t0 = time.monotonic()
    for t in ts:
        t.start()
    for t in ts:
        t.join(timeout)
    return out, time.monotonic() - t0, any(t.is_alive() for t in ts)


def case_stress():
    d = scratch()
    nrrd, _ = make_volumes(d, 48)
    s = Server(nrrd, '--max-renders=4', '--timeout=5')
    rng = random.Random(7)
    ref = s.get('/render.png', {'size': '96', 'tf': 'head'})[1]
    # The same workload three times: the first warms up (what is allocated once,
    # thread stacks and arenas), the last two must not grow the server.
    rss = []
    for rnd in range(3):
        t0 = time.monotonic()
        seen = {}
        for i in range(1000):
            st = malformed(s, rng, i)
            seen[st] = seen.get(st, 0) + 1
        t_bad = time.monotonic() - t0
        print('round %d: 1000 malformed in %.1f s:' % (rnd, t_bad), json.dumps(seen, sort_keys=True))
        check(t_bad < 120, '1000 malformed requests in bounded time (%.1f s)' % t_bad)
        check(not any(k.startswith('HTTP/1.1 200') or k.startswith('HTTP/1.1 5') or k == 'timeout'
                      for k in seen),
              'no malformed request rendered or failed the server: %r' % seen)
        out, t_cl, hung = clients(s, 20, 5, 120)
        counts = {str(k): out.count(k) for k in set(out)}
        print('round %d: 20 clients x 5 renders in %.1f s:' % (rnd, t_cl), counts)
        check(not hung and out.count(200) == 100, 'every client got its 100 frames (%r)' % counts)
        check(all(k in (200, 503) for k in out), 'replies are 200 or 503 (busy): %r' % counts)
        check(t_cl < 120, 'concurrent clients in bounded time')
        time.sleep(0.5)
        rss.append(s.rss_kib())
    info = s.info()
    check(info['served']['renders_now'] == 0, 'no render left')
    check(s.get('/render.png', {'size': '96', 'tf': 'head'})[1] == ref, 'still serving the same image')
    print('rss: %s KiB after each round' % rss)
    grow = rss[2] - rss[1]
    if s.sanitized():
        print('rss: sanitizer build, growth not judged (its allocator quarantines; leaks are '
              'checked at exit)')
    else:
        check(grow < 4 * 1024, 'no memory growth after the first round (%+d KiB)' % grow)
    s.stop()


{'bytes': case_bytes, 'errors': case_errors, 'cancel': case_cancel, 'stress': case_stress,
 'levels': case_levels}[CASE]()
if failures:
    print('%d failure(s)' % len(failures))
    sys.exit(1)
print('ok')
