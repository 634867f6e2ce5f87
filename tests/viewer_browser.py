#!/usr/bin/env python3
"""rf-view's page in a real browser: headless Chromium driven by Selenium
through Debian's chromedriver (nothing downloaded). Load the page, drag,
wheel, toggle shading; check that the image changed, the stats updated, the
copied rf-render command writes the page's PNG byte for byte, and that a
screenshot is not blank.

usage: viewer_browser.py RF_VIEW RF_RENDER RF_GEN SCRATCH_DIR [SCREENSHOT.png]
Exits 77 (skipped) with a message when chromium, chromedriver or selenium is
absent.
"""
import base64
import os
import select
import shlex
import shutil
import signal
import struct
import subprocess
import sys
import time
import zlib

RF_VIEW, RF_RENDER, RF_GEN, SCRATCH = sys.argv[1:5]
SHOT = sys.argv[5] if len(sys.argv) > 5 else None
CHROMIUM = shutil.which('chromium') or '/usr/bin/chromium'
DRIVER = '/usr/bin/chromedriver'


def skip(why):
    print('SKIP: %s (bash scripts/quickstart.sh installs chromium, chromium-driver and '
          'python3-selenium)' % why)
    sys.exit(77)


if not os.path.exists(CHROMIUM):
    skip('chromium is not installed')
if not os.path.exists(DRIVER):
    skip('chromedriver (chromium-driver) is not installed')
try:
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service
    from selenium.webdriver.common.action_chains import ActionChains
    from selenium.webdriver.common.actions.wheel_input import ScrollOrigin
    from selenium.webdriver.common.by import By
except ImportError:
    skip('python3-selenium is not installed')

failures = []


def check(cond, what):
    if not cond:
        failures.append(what)
        print('FAIL:', what, flush=True)


def png_pixels(data):
    """Decode an 8-bit RGB or RGBA PNG: (width, height, channels, rows)."""
    assert data[:8] == b'\x89PNG\r\n\x1a\n'
    pos, idat, ihdr = 8, b'', None
    while pos < len(data):
        n, kind = struct.unpack('>I4s', data[pos:pos + 8])
        body = data[pos + 8:pos + 8 + n]
        if kind == b'IHDR':
            ihdr = struct.unpack('>IIBBBBB', body)
        elif kind == b'IDAT':
            idat += body
        pos += 12 + n
    w, h, depth, ctype = ihdr[:4]
    assert depth == 8 and ctype in (2, 6), ihdr
    ch = 3 if ctype == 2 else 4
    raw = zlib.decompress(idat)
    stride = w * ch
    rows, prev = [], bytearray(stride)
    for y in range(h):
        f = raw[y * (stride + 1)]
        line = bytearray(raw[y * (stride + 1) + 1:(y + 1) * (stride + 1)])
        for i in range(stride):
            a = line[i - ch] if i >= ch else 0
            b = prev[i]
            c = prev[i - ch] if i >= ch else 0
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


def main():
    d = os.path.join(SCRATCH, 'browser')
    shutil.rmtree(d, ignore_errors=True)
    os.makedirs(d)
    vol = os.path.join(d, 'head.nrrd')
    subprocess.run([RF_GEN, 'head', '--size=96', '-o', vol], check=True, stdout=subprocess.DEVNULL)
    server = subprocess.Popen([RF_VIEW, '--volume=' + vol, '--listen=127.0.0.1:0', '--workers=2',
                               '--tf=head', '--size=384'], stdout=subprocess.PIPE)
    ready, _, _ = select.select([server.stdout], [], [], 120)
    line = server.stdout.readline().decode() if ready else ''
    check(line.startswith('rf-view: serving http://127.0.0.1:'), 'serving line: %r' % line)
    url = line.split('serving ', 1)[1].strip()
    opts = webdriver.ChromeOptions()
    opts.binary_location = CHROMIUM
    for a in ('--headless=new', '--no-sandbox', '--disable-gpu', '--disable-dev-shm-usage',
              '--window-size=1000,720', '--user-data-dir=' + os.path.join(d, 'profile'),
              '--no-first-run', '--disable-extensions'):
        opts.add_argument(a)
    driver = webdriver.Chrome(service=Service(executable_path=DRIVER), options=opts)
    driver.set_script_timeout(60)
    try:
        run(driver, url, d)
    finally:
        driver.quit()
        server.send_signal(signal.SIGTERM)
        check(server.wait(60) == 0, 'rf-view exits 0')


def wait_for(driver, js, timeout=60):
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        v = driver.execute_script(js)
        if v:
            return v
        time.sleep(0.05)
    return None


IMAGE_SUM = '''
const img = document.getElementById('view');
if (!img.complete || !img.naturalWidth) return null;
const c = document.createElement('canvas');
c.width = img.naturalWidth; c.height = img.naturalHeight;
const g = c.getContext('2d'); g.drawImage(img, 0, 0);
const px = g.getImageData(0, 0, c.width, c.height).data;
let h = 2166136261 >>> 0, lit = 0;
for (let i = 0; i < px.length; i += 4) {
  h = Math.imul(h ^ (px[i] | px[i + 1] << 8 | px[i + 2] << 16), 16777619) >>> 0;
  if (px[i] + px[i + 1] + px[i + 2] > 30) lit++;
}
return [h, lit, c.width, c.height];
'''

STATE = '''
const s = document.getElementById('stats');
return {frames: Number(s.dataset.frames), kind: s.dataset.kind || '',
        drag: Number(s.dataset.dragFrames || 0),
        azimuth: document.getElementById('view').dataset.azimuth || '',
        time: document.getElementById('st-time').textContent,
        level: document.getElementById('st-level').textContent,
        fetches: document.getElementById('st-fetches').textContent,
        held: document.getElementById('st-held').textContent,
        command: document.getElementById('command').textContent,
        status: document.getElementById('status').textContent};
'''


def settle(driver, after):
    """Wait for a full frame newer than frame count `after`."""
    return wait_for(driver, "const s = document.getElementById('stats'); return "
                    "Number(s.dataset.frames) > %d && s.dataset.kind === 'full' && "
                    "document.getElementById('view').complete;" % after)


def run(driver, url, d):
    driver.get(url)
    check(settle(driver, 0), 'the first full frame arrives')
    s0 = driver.execute_script(STATE)
    i0 = wait_for(driver, 'return (function(){%s})()' % IMAGE_SUM)
    print('first frame:', s0['time'], '|', s0['level'], '| lit pixels', i0[1])
    check(i0 and i0[1] > 1000 and i0[2] == 384, 'the first frame shows the volume (%r)' % (i0,))
    check('token' not in driver.current_url, 'the token left the address bar')
    # Drag to turn.
    img = driver.find_element(By.ID, 'view')
    chain = ActionChains(driver, duration=30).move_to_element(img).click_and_hold()
    for _ in range(12):
        chain = chain.move_by_offset(8, 3).pause(0.03)
    chain.release().perform()
    check(settle(driver, s0['frames']), 'a full frame after the drag')
    time.sleep(0.5)
    settle(driver, 0)
    s1 = driver.execute_script(STATE)
    i1 = driver.execute_script(IMAGE_SUM)
    print('after drag:', s1['time'], '| azimuth', s1['azimuth'], '| frames', s1['frames'],
          '| drag frames', s1['drag'])
    check(i1 and i1[0] != i0[0], 'the image changed with the drag')
    check(s1['azimuth'] != s0['azimuth'], 'the azimuth changed (%s -> %s)' % (s0['azimuth'], s1['azimuth']))
    check(s1['frames'] > s0['frames'] and s1['time'] != s0['time'], 'the stats updated')
    check(s1['drag'] >= 1, 'reduced frames while dragging (%d)' % s1['drag'])
    check(not s1['status'], 'no error shown: %r' % s1['status'])
    # Wheel to zoom.
    ActionChains(driver).scroll_from_origin(ScrollOrigin.from_element(img), 0, -300).perform()
    check(settle(driver, s1['frames']), 'a full frame after the wheel')
    time.sleep(0.4)
    settle(driver, 0)
    zoom = driver.execute_script('return window.rfView.state().view.zoom')
    check(zoom > 1.05, 'the wheel zoomed in (%r)' % zoom)
    # Shading off.
    s2 = driver.execute_script(STATE)
    i2 = driver.execute_script(IMAGE_SUM)
    driver.find_element(By.ID, 'shading').click()
    check(settle(driver, s2['frames']), 'a frame after toggling shading')
    i3 = driver.execute_script(IMAGE_SUM)
    check(i3 and i3[0] != i2[0], 'shading changed the image')
    driver.find_element(By.ID, 'shading').click()
    check(settle(driver, driver.execute_script(STATE)['frames']), 'shading back on')
    # The page's own PNG against the command it offers.
    s3 = driver.execute_script(STATE)
    b64 = driver.execute_async_script('''
const done = arguments[arguments.length - 1];
const r = new FileReader();
r.onload = () => done(r.result.split(',')[1]);
r.onerror = () => done('');
r.readAsDataURL(window.rfView.lastFullPng());''')
    page_png = base64.b64decode(b64)
    words = shlex.split(s3['command'])
    check(words and words[0] == 'rf-render', 'a command: %r' % s3['command'])
    out = os.path.join(d, 'from-command.png')
    words = [RF_RENDER] + [('--output=' + out if w.startswith('--output=') else w) for w in words[1:]]
    subprocess.run(words + ['--quiet'], check=True)
    with open(out, 'rb') as f:
        check(f.read() == page_png, 'the copied rf-render command writes the page\'s PNG')
    print('command:', s3['command'])
    # The screenshot: not blank.
    shot = driver.get_screenshot_as_png()
    w, h, ch, rows = png_pixels(shot)
    colours = set()
    for y in range(0, h, 4):
        r = rows[y]
        for x in range(0, w, 4):
            colours.add(r[x * ch:x * ch + 3])
    print('screenshot: %dx%d, %d colours' % (w, h, len(colours)))
    check(len(colours) > 100, 'the screenshot is not blank (%d colours)' % len(colours))
    if SHOT:
        with open(SHOT, 'wb') as f:
            f.write(shot)
        print('screenshot written to', SHOT)


main()
if failures:
    print('%d failure(s)' % len(failures))
    sys.exit(1)
print('ok')
