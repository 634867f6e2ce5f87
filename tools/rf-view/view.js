// rf-view's page: drag to turn, wheel to zoom, the transfer function and
// view controls; frames come from GET /render.png. While the view moves, the
// page asks for a reduced size (one frame in flight, the newest position next);
// when it rests, the full frame. Every request carries this page's client id,
// so the server cancels this page's stale render when a newer one arrives.
'use strict';
(function () {
  const $ = (id) => document.getElementById(id);
  const img = $('view');
  const client = Array.from(crypto.getRandomValues(new Uint8Array(8)),
    (b) => b.toString(16).padStart(2, '0')).join('');
  const REST_MS = 200;
  let info = null;
  let defaults = {};
  const view = { azimuth: 30, elevation: 20, zoom: 1 };
  let width = 256, height = 256;
  let inflight = null;      // {ctl, kind}
  let pending = null;       // the kind to send when the frame in flight ends
  let restTimer = 0;
  let frames = 0;
  let dragFrames = 0;       // reduced frames shown while moving
  let lastFull = null;      // {blob, command}
  let shownUrl = null;

  // Numbers as the request and the command line give them.
  const num = (x, digits) => String(Number(x.toFixed(digits)));

  function tfSpec() {
    if ($('mode-preset').checked && $('preset').value) return $('preset').value;
    let a = Number($('ramp-a').value), b = Number($('ramp-b').value);
    if (b <= a) b = Math.min(1, a + 0.01);
    return 'ramp:' + num(a, 2) + ',' + num(b, 2) + ',' + num(Number($('ramp-k').value), 2);
  }

  function sizeText(w, h) { return w === h ? String(w) : w + 'x' + h; }

  // Every render parameter: the server's defaults, then the page's state.
  function renderParams(kind) {
    const p = Object.assign({}, defaults);
    p.azimuth = num(view.azimuth, 2);
    p.elevation = num(view.elevation, 2);
    p.zoom = num(view.zoom, 3);
    p.projection = $('projection').value;
    p.tf = tfSpec();
    p.shading = $('shading').checked ? '1' : '0';
    p.shadows = $('shadows').checked ? '1' : '0';
    // A light replaces the headlight: sent when typed, or when rf-view was
    // started with one (then an empty field keeps that one).
    const light = $('light').value.trim();
    if (light) p.light = light;
    else if (defaults.light !== undefined) p.light = defaults.light;
    else delete p.light;
    let w = width, h = height;
    if (kind === 'drag') {
      const div = Math.max(w, h) > 384 ? 4 : 2;
      w = Math.max(16, Math.round(w / div));
      h = Math.max(16, Math.round(h / div));
    }
    p.size = sizeText(w, h);
    return p;
  }

  function shellWord(s) {
    return /^[A-Za-z0-9_./:,=+%@-]+$/.test(s) ? s : "'" + s.replace(/'/g, "'\\''") + "'";
  }

  // The rf-render command line that writes the same PNG as the full frame.
  function commandFor(p) {
    const words = [info ? info.command : 'rf-render'];
    for (const name of Object.keys(p)) {
      const v = p[name];
      if (name === 'shading' || name === 'no-skip' || name === 'shadows') {
        if (v === '1') words.push('--' + name);
      } else {
        words.push(shellWord('--' + name + '=' + v));
      }
    }
    words.push('--output=view.png');
    return words.join(' ');
  }

  function status(text) { $('status').textContent = text || ''; }

  function show(blob, st, kind, roundTrip, p) {
    if (shownUrl) URL.revokeObjectURL(shownUrl);
    shownUrl = URL.createObjectURL(blob);
    img.src = shownUrl;
    img.dataset.kind = kind;
    img.dataset.azimuth = p.azimuth;
    frames++;
    $('st-time').textContent = num(st.ms || 0, 1) + ' ms server, ' + num(roundTrip, 1) + ' ms round trip';
    $('st-image').textContent = st.width + '\u00d7' + st.height + (kind === 'drag' ? ' (moving)' : '');
    $('st-level').textContent = String(st.level) + (st.width === width && st.height === height
      ? ' (full resolution)' : ' (reduced size ' + st.width + '\u00d7' + st.height + ')');
    $('st-fetches').textContent = String(st.fetches);
    $('st-decomp').textContent = String(st.decompressions);
    $('st-held').textContent = st.cells_held + ' of ' + st.cells_total;
    $('st-frames').textContent = String(frames);
    $('stats').dataset.frames = String(frames);
    $('stats').dataset.kind = kind;
    if (kind === 'drag') $('stats').dataset.dragFrames = String(++dragFrames);
    if (kind === 'full') {
      lastFull = { blob: blob, command: commandFor(p) };
      $('command').textContent = lastFull.command;
    }
  }

  // kind: 'drag' (reduced, never more than one in flight) or 'full'.
  function request(kind) {
    if (kind === 'drag' && inflight && inflight.kind === 'drag') {
      pending = 'drag';
      return;
    }
    if (kind === 'full') pending = null;
    if (inflight) inflight.ctl.abort(); // the server cancels it too: same client
    const ctl = new AbortController();
    const mine = { ctl: ctl, kind: kind };
    inflight = mine;
    const p = renderParams(kind);
    const q = new URLSearchParams(p);
    q.set('client', client);
    const t0 = performance.now();
    fetch('/render.png?' + q.toString(), { signal: ctl.signal, cache: 'no-store', credentials: 'same-origin' })
      .then(async (r) => {
        if (r.status === 409) return; // replaced by a newer frame of ours
        if (!r.ok) throw new Error('HTTP ' + r.status + ': ' + (await r.text()).trim());
        const st = JSON.parse(r.headers.get('X-RF-Stats') || '{}');
        const blob = await r.blob();
        if (inflight !== mine) return;
        status('');
        show(blob, st, kind, performance.now() - t0, p);
      })
      .catch((e) => { if (e.name !== 'AbortError') status(e.message); })
      .finally(() => {
        if (inflight !== mine) return;
        inflight = null;
        if (pending) {
          const k = pending;
          pending = null;
          request(k);
        }
      });
  }

  function moved() {
    request('drag');
    clearTimeout(restTimer);
    restTimer = setTimeout(() => request('full'), REST_MS);
  }

  // ---- drag and wheel ----
  let drag = null;
  img.addEventListener('pointerdown', (e) => {
    if (e.button !== 0) return;
    drag = { x: e.clientX, y: e.clientY };
    img.setPointerCapture(e.pointerId);
    img.classList.add('dragging');
    e.preventDefault();
  });
  img.addEventListener('pointermove', (e) => {
    if (!drag) return;
    const dx = e.clientX - drag.x, dy = e.clientY - drag.y;
    if (dx === 0 && dy === 0) return;
    drag = { x: e.clientX, y: e.clientY };
    view.azimuth = ((view.azimuth - dx * 0.5) % 360 + 360) % 360;
    view.elevation = Math.max(-89, Math.min(89, view.elevation + dy * 0.5));
    request('drag');
    clearTimeout(restTimer);
  });
  const endDrag = () => {
    if (!drag) return;
    drag = null;
    img.classList.remove('dragging');
    clearTimeout(restTimer);
    restTimer = setTimeout(() => request('full'), REST_MS);
  };
  img.addEventListener('pointerup', endDrag);
  img.addEventListener('pointercancel', endDrag);
  img.addEventListener('wheel', (e) => {
    e.preventDefault();
    view.zoom = Math.max(0.05, Math.min(100, view.zoom * Math.exp(-e.deltaY * 0.0015)));
    moved();
  }, { passive: false });

  // ---- controls ----
  for (const id of ['ramp-a', 'ramp-b', 'ramp-k']) {
    $(id).addEventListener('input', () => {
      $(id + '-v').textContent = $(id).value;
      $('mode-ramp').checked = true;
      moved();
    });
  }
  $('preset').addEventListener('change', () => { $('mode-preset').checked = true; request('full'); });
  for (const id of ['mode-preset', 'mode-ramp', 'shading', 'shadows', 'light', 'projection']) {
    $(id).addEventListener('change', () => request('full'));
  }
  $('size').addEventListener('change', () => {
    const m = /^(\d+)(?:x(\d+))?$/.exec($('size').value);
    width = Number(m[1]);
    height = Number(m[2] || m[1]);
    img.style.width = width + 'px';
    img.style.height = height + 'px';
    request('full');
  });
  $('reset').addEventListener('click', () => {
    view.azimuth = Number(defaults.azimuth);
    view.elevation = Number(defaults.elevation);
    view.zoom = Number(defaults.zoom);
    request('full');
  });
  $('download').addEventListener('click', () => {
    if (!lastFull) return;
    const a = document.createElement('a');
    a.href = URL.createObjectURL(lastFull.blob);
    a.download = 'rf-view.png';
    document.body.appendChild(a);
    a.click();
    a.remove();
    setTimeout(() => URL.revokeObjectURL(a.href), 1000);
  });
  $('copy').addEventListener('click', async () => {
    const text = lastFull ? lastFull.command : '';
    try {
      await navigator.clipboard.writeText(text);
      status('copied: ' + text);
    } catch (e) {
      const t = document.createElement('textarea');
      t.value = text;
      document.body.appendChild(t);
      t.select();
      document.execCommand('copy');
      t.remove();
      status('copied');
    }
  });

  function setup(i) {
    info = i;
    defaults = {};
    for (const name of i.params) {
      const v = i.defaults[name];
      if (v !== undefined && v !== null) defaults[name] = String(v);
    }
    view.azimuth = Number(defaults.azimuth);
    view.elevation = Number(defaults.elevation);
    view.zoom = Number(defaults.zoom);
    $('projection').value = defaults.projection;
    $('shading').checked = defaults.shading === '1';
    $('shadows').checked = defaults.shadows === '1';
    $('light').value = defaults.light !== undefined ? defaults.light : '';
    const sel = $('preset');
    for (const p of i.presets) {
      const o = document.createElement('option');
      o.value = p.name;
      o.textContent = p.name;
      o.title = p.description;
      sel.appendChild(o);
    }
    const ramp = /^ramp:([^,]+),([^,]+),([^,]+)$/.exec(defaults.tf);
    if (ramp) {
      [['ramp-a', ramp[1]], ['ramp-b', ramp[2]], ['ramp-k', ramp[3]]].forEach(([id, v]) => {
        $(id).value = v;
        $(id + '-v').textContent = v;
      });
    } else if (i.presets.some((p) => p.name === defaults.tf)) {
      sel.value = defaults.tf;
      $('mode-preset').checked = true;
    }
    const sizes = [128, 256, 384, 512, 768, 1024].filter((s) => s <= i.limits.max_size);
    const def = defaults.size;
    const opts = sizes.map(String);
    if (!opts.includes(def)) opts.push(def);
    for (const s of opts) {
      const o = document.createElement('option');
      o.value = s;
      o.textContent = s.includes('x') ? s : s + '\u00b2';
      $('size').appendChild(o);
    }
    $('size').value = def;
    const m = /^(\d+)(?:x(\d+))?$/.exec(def);
    width = Number(m[1]);
    height = Number(m[2] || m[1]);
    img.style.width = width + 'px';
    img.style.height = height + 'px';
    const v = i.volume;
    $('volume').textContent = v.path + ' \u2014 ' + v.dims.join('\u00d7') + ', ' + i.provider +
      ', cells of ' + i.cells.edge + ' (' + i.cells.total + '), ' + i.start.workers + ' workers, cache ' + i.start.cache;
    request('full');
  }

  // The token came in the URL; the server set its cookie: keep it out of sight.
  if (location.search.includes('token=')) history.replaceState(null, '', '/');
  fetch('/info', { cache: 'no-store', credentials: 'same-origin' })
    .then((r) => (r.ok ? r.json() : r.text().then((t) => { throw new Error(t.trim()); })))
    .then(setup)
    .catch((e) => status(e.message));
  // For tests and the console: the state, and the last full frame's PNG.
  window.rfView = {
    request: request,
    state: () => ({ view: view, width: width, height: height, frames: frames }),
    lastFullPng: () => (lastFull ? lastFull.blob : null),
  };
})();
