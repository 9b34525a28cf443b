// The spacetime editor page: draws the clip on a 2D canvas with its own
// small perspective camera, and drives the server's JSON API
// (docs/editor-api.md). No libraries.
'use strict';
(() => {
  const $ = (id) => document.getElementById(id);
  const SPACINGS = [2, 4, 8, 16, 32, 64, 128, 256];
  const LABELS = 64; // width of the timeline's row labels, px

  // What tests and scripts may read: window.editor.
  const E = (window.editor = {
    ready: false, // clip and first session loaded
    busy: false, // a request is in flight or queued
    fits: 0, // state answers received
    frame: 0,
    clip: null,
    state: null,
    error: null,
    lastRoundTripMs: null,
    screenOf: null, // (point index) -> {x, y} in page coordinates
    setFrame: null,
  });

  const view = $('view');
  const ctx = view.getContext('2d');
  const timeline = $('timeline');
  const tctx = timeline.getContext('2d');
  const cam = { yaw: 0.6, pitch: 0.25, dist: 400, target: [0, 90, 0], fov: 0.8 };
  let points = null; // edited motion points, flat
  let pending = 0;
  let chain = Promise.resolve();
  let drag = null; // joint drag in progress
  let orbit = null; // camera drag in progress
  let hover = -1;
  let selectedPin = null;
  let playing = false;
  let lastTick = 0;
  let playClock = 0;

  // ---- API ----------------------------------------------------------
  // Every request carries X-Spacetime: 1, which the server requires of
  // changes without a JSON body (undo, redo, save, delete, a new session):
  // a page of another site cannot send it without a CORS preflight, which
  // the server never grants.
  const HEADERS = { 'X-Spacetime': '1' };

  async function api(method, path, body) {
    const opts = { method, headers: { ...HEADERS } };
    if (body !== undefined) {
      opts.headers['Content-Type'] = 'application/json';
      opts.body = JSON.stringify(body);
    }
    const t0 = performance.now();
    const r = await fetch(path, opts);
    const text = await r.text();
    let data;
    try {
      data = JSON.parse(text);
    } catch (_) {
      data = { error: text };
    }
    E.lastRoundTripMs = performance.now() - t0;
    if (!r.ok) {
      const e = new Error(data.error || r.statusText);
      e.status = r.status;
      throw e;
    }
    return data;
  }

  // Requests run one at a time, in order.
  function serial(fn) {
    pending++;
    E.busy = true;
    const p = chain.then(fn);
    chain = p.catch(() => {}).then(() => {
      pending--;
      E.busy = pending > 0;
    });
    return p;
  }

  async function sessionCall(method, suffix, body) {
    const path = `/api/sessions/${E.state.session}${suffix}`;
    try {
      return await api(method, path, body);
    } catch (e) {
      if (e.status === 404 && /no session/.test(e.message)) {
        // The server dropped this tab's session (too many tabs): start over.
        applyState(await api('POST', '/api/sessions'));
        throw new Error('the server closed this session; the edits were lost, start again');
      }
      throw e;
    }
  }

  function edit(method, suffix, body) {
    return serial(async () => {
      try {
        applyState(await sessionCall(method, suffix, body));
      } catch (e) {
        showError(e);
        throw e;
      }
    });
  }

  function showError(e) {
    E.error = e.message;
    $('status').textContent = e.message;
    $('status').className = 'error';
  }

  function applyState(s) {
    E.state = s;
    if (s.points) points = s.points;
    E.fits++;
    E.error = null;
    renderPanel();
    draw();
    drawTimeline();
    refreshRobot();
  }

  // The robot (serve --robot): the edited motion retargeted onto it by
  // the server, fetched again when the session's revision changes.
  function refreshRobot() {
    if (!E.robotModel || !$('robot').checked || !E.state) return;
    const rev = E.state.revision;
    if (E.robot && E.robot.revision === rev) return;
    if (E.robotPending === rev) return;
    E.robotPending = rev;
    api('GET', `/api/sessions/${E.state.session}/robot`)
      .then((r) => {
        E.robotPending = null;
        if (E.state && r.revision === E.state.revision) {
          E.robot = r;
          draw();
        } else {
          refreshRobot();
        }
      })
      .catch((e) => {
        E.robotPending = null;
        showError(e);
      });
  }

  // ---- camera -------------------------------------------------------
  function basis() {
    const cp = Math.cos(cam.pitch);
    const dir = [cp * Math.sin(cam.yaw), Math.sin(cam.pitch), cp * Math.cos(cam.yaw)];
    const eye = [0, 1, 2].map((i) => cam.target[i] + cam.dist * dir[i]);
    const f = norm(sub(cam.target, eye));
    const r = norm(cross(f, [0, 1, 0]));
    const u = cross(r, f);
    const h = view.clientHeight || 1;
    const focal = (0.5 * h) / Math.tan(cam.fov / 2);
    return { eye, f, r, u, focal, cx: view.clientWidth / 2, cy: h / 2 };
  }
  const sub = (a, b) => [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
  const add = (a, b) => [a[0] + b[0], a[1] + b[1], a[2] + b[2]];
  const mul = (a, s) => [a[0] * s, a[1] * s, a[2] * s];
  const dot = (a, b) => a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
  const cross = (a, b) => [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]];
  const norm = (a) => mul(a, 1 / (Math.hypot(a[0], a[1], a[2]) || 1));

  function project(B, p) {
    const d = sub(p, B.eye);
    const z = dot(d, B.f);
    if (z <= 1e-6) return null;
    return { x: B.cx + (B.focal * dot(d, B.r)) / z, y: B.cy - (B.focal * dot(d, B.u)) / z, z };
  }

  // The point of the plane through `p0` facing the camera under screen
  // point (sx, sy).
  function unproject(B, sx, sy, p0) {
    const dir = norm(add(add(B.f, mul(B.r, (sx - B.cx) / B.focal)), mul(B.u, -(sy - B.cy) / B.focal)));
    const t = dot(sub(p0, B.eye), B.f) / dot(dir, B.f);
    return add(B.eye, mul(dir, t));
  }

  function pointAt(flat, frame, i, perFrame) {
    const n = perFrame || E.clip.points_per_frame;
    const k = 3 * (frame * n + i);
    return [flat[k], flat[k + 1], flat[k + 2]];
  }

  function frameTo() {
    const c = E.clip;
    const lo = [Infinity, Infinity, Infinity];
    const hi = [-Infinity, -Infinity, -Infinity];
    for (let k = 0; k < c.original.length; k += 3) {
      for (let a = 0; a < 3; a++) {
        lo[a] = Math.min(lo[a], c.original[k + a]);
        hi[a] = Math.max(hi[a], c.original[k + a]);
      }
    }
    E.ground = lo[1];
    E.bounds = { lo, hi };
    // The camera follows the figure's root; panning moves it off the root.
    cam.pan = [0, 0, 0];
    cam.dist = (1.1 * c.height) / Math.tan(cam.fov / 2);
    follow();
  }

  function follow() {
    const flat = points || E.clip.original;
    const root = pointAt(flat, E.frame, 0);
    cam.target = add([root[0], E.ground + 0.5 * E.clip.height, root[2]], cam.pan);
  }

  // ---- drawing ------------------------------------------------------
  function resize(canvas, g) {
    const dpr = window.devicePixelRatio || 1;
    const w = Math.max(1, Math.round(canvas.clientWidth * dpr));
    const h = Math.max(1, Math.round(canvas.clientHeight * dpr));
    if (canvas.width !== w || canvas.height !== h) {
      canvas.width = w;
      canvas.height = h;
    }
    g.setTransform(dpr, 0, 0, dpr, 0, 0);
  }

  function drawFigure(B, flat, frame, color, width, dots, figure) {
    const c = figure || E.clip;
    const n = c.points_per_frame;
    const scr = new Array(n);
    for (let i = 0; i < n; i++) scr[i] = project(B, pointAt(flat, frame, i, n));
    ctx.strokeStyle = color;
    ctx.lineWidth = width;
    ctx.lineCap = 'round';
    ctx.beginPath();
    for (let i = 0; i < n; i++) {
      const p = c.parents[i];
      if (p === null || !scr[i] || !scr[p]) continue;
      ctx.moveTo(scr[p].x, scr[p].y);
      ctx.lineTo(scr[i].x, scr[i].y);
    }
    ctx.stroke();
    if (dots) {
      ctx.fillStyle = color;
      for (let j = 0; j < c.joints.length; j++) {
        if (!scr[j]) continue;
        ctx.beginPath();
        ctx.arc(scr[j].x, scr[j].y, j === hover ? 5 : 2.5, 0, 2 * Math.PI);
        ctx.fill();
      }
    }
    return scr;
  }

  function drawGrid(B) {
    const { lo, hi } = E.bounds;
    const step = E.clip.height / 2;
    const m = E.clip.height;
    const x0 = Math.floor((lo[0] - m) / step) * step;
    const x1 = Math.ceil((hi[0] + m) / step) * step;
    const z0 = Math.floor((lo[2] - m) / step) * step;
    const z1 = Math.ceil((hi[2] + m) / step) * step;
    const y = E.ground;
    ctx.strokeStyle = '#ddddd5';
    ctx.lineWidth = 1;
    ctx.beginPath();
    const line = (a, b) => {
      const p = project(B, a);
      const q = project(B, b);
      if (p && q) {
        ctx.moveTo(p.x, p.y);
        ctx.lineTo(q.x, q.y);
      }
    };
    for (let x = x0; x <= x1 + 1e-9; x += step) line([x, y, z0], [x, y, z1]);
    for (let z = z0; z <= z1 + 1e-9; z += step) line([x0, y, z], [x1, y, z]);
    ctx.stroke();
  }

  function draw() {
    if (!E.clip) return;
    resize(view, ctx);
    ctx.clearRect(0, 0, view.clientWidth, view.clientHeight);
    const B = basis();
    drawGrid(B);
    const f = E.frame;
    drawFigure(B, E.clip.original, f, 'rgba(120,120,120,0.35)', 3, false);
    if (E.robot && $('robot').checked && f < E.robot.frames) {
      drawFigure(B, E.robot.points, f, 'rgba(214,90,20,0.85)', 3, false, E.robot);
    }
    const scr = drawFigure(B, points || E.clip.original, f, '#1f4e9a', 2.5, true);
    // Pins at this frame: their targets, and a line to the joint if apart.
    for (const pin of E.state ? E.state.pins : []) {
      if (f < pin.frames[0] || f >= pin.frames[1]) continue;
      const j = pin.joint_index;
      const sel = selectedPin === pin.id;
      if (pin.position) {
        const t = project(B, pin.position);
        if (t) {
          ctx.strokeStyle = sel ? '#d00' : '#e07000';
          ctx.lineWidth = 2;
          ctx.beginPath();
          ctx.arc(t.x, t.y, 7, 0, 2 * Math.PI);
          ctx.stroke();
          if (scr[j]) {
            ctx.setLineDash([3, 3]);
            ctx.beginPath();
            ctx.moveTo(t.x, t.y);
            ctx.lineTo(scr[j].x, scr[j].y);
            ctx.stroke();
            ctx.setLineDash([]);
          }
        }
      } else if (scr[j]) {
        ctx.strokeStyle = '#7a2ab0';
        ctx.lineWidth = 2;
        ctx.strokeRect(scr[j].x - 6, scr[j].y - 6, 12, 12);
      }
    }
    if (drag && drag.target) {
      const t = project(B, drag.target);
      if (t) {
        ctx.fillStyle = '#d00';
        ctx.beginPath();
        ctx.arc(t.x, t.y, 4, 0, 2 * Math.PI);
        ctx.fill();
      }
    }
    $('frame-label').textContent = `${f} / ${E.clip.frames - 1}`;
  }

  function drawTimeline() {
    if (!E.clip) return;
    resize(timeline, tctx);
    const w = timeline.clientWidth;
    const h = timeline.clientHeight;
    const n = E.clip.frames;
    const x = (fr) => (fr / Math.max(1, n - 1)) * (w - LABELS - 4) + LABELS;
    tctx.clearRect(0, 0, w, h);
    const row = (y, ranges, color) => {
      tctx.fillStyle = color;
      for (const [a, b] of ranges) tctx.fillRect(x(a), y, Math.max(2, x(b) - x(a)), 9);
    };
    tctx.fillStyle = '#888';
    tctx.font = '10px system-ui';
    tctx.fillText('pins', 6, 12);
    tctx.fillText('left foot', 6, 30);
    tctx.fillText('right foot', 6, 48);
    const pins = E.state ? E.state.pins.map((p) => [p.frames[0], p.frames[1]]) : [];
    row(4, pins, '#e07000');
    row(22, E.clip.contacts.left, 'rgba(31,78,154,0.55)');
    row(40, E.clip.contacts.right, 'rgba(40,140,70,0.55)');
    tctx.fillStyle = '#d00';
    tctx.fillRect(x(E.frame) - 1, 0, 2, h);
  }

  // ---- panel --------------------------------------------------------
  function renderPanel() {
    const s = E.state;
    $('undo').disabled = !s.can_undo;
    $('redo').disabled = !s.can_redo;
    $('export').href = `/api/sessions/${s.session}/export.bvh`;
    const si = SPACINGS.indexOf(s.options.coarsest_spacing);
    if (si >= 0) $('spacing').value = String(si);
    $('spacing-out').textContent = String(s.options.coarsest_spacing);
    $('levels').value = String(s.options.levels);
    $('hold-feet').checked = s.options.hold_feet;
    $('exact').checked = s.options.exact;
    const ul = $('pins');
    ul.textContent = '';
    for (const pin of s.pins) ul.appendChild(pinItem(pin));
    const fit = s.fit;
    $('fit-summary').textContent =
      `${fit.constrained_frames} constrained frames; max error ${fit.max_error_percent.toFixed(4)}% ` +
      `of height; fit ${fit.milliseconds.toFixed(1)} ms`;
    const tb = document.querySelector('#levels-table tbody');
    tb.textContent = '';
    fit.levels.forEach((l, k) => {
      const tr = document.createElement('tr');
      for (const v of [k + 1, l.frames_per_knot, l.max_error_percent.toFixed(4)]) {
        const td = document.createElement('td');
        td.textContent = String(v);
        tr.appendChild(td);
      }
      // The frame of the level's largest error: a click goes there.
      const at = document.createElement('td');
      if (l.max_error_frame === null || l.max_error_frame === undefined) {
        at.textContent = '-';
      } else {
        const b = document.createElement('button');
        b.type = 'button';
        b.className = 'frame-link';
        b.textContent = String(l.max_error_frame);
        b.title = `go to frame ${l.max_error_frame}`;
        b.addEventListener('click', () => setFrame(l.max_error_frame));
        at.appendChild(b);
      }
      tr.appendChild(at);
      const ms = document.createElement('td');
      ms.textContent = l.milliseconds.toFixed(2);
      tr.appendChild(ms);
      tb.appendChild(tr);
    });
    const rt = E.lastRoundTripMs === null ? '' : ` · round trip ${E.lastRoundTripMs.toFixed(0)} ms`;
    $('status').className = '';
    $('status').textContent = `fit ${fit.milliseconds.toFixed(1)} ms${rt} · ${s.pins.length} pins`;
  }

  function pinBody(pin, changes) {
    const b = {
      joint: pin.joint_index,
      frames: pin.frames.slice(),
      position: pin.position,
      orientation: pin.orientation,
    };
    return Object.assign(b, changes);
  }

  function pinItem(pin) {
    const li = document.createElement('li');
    li.dataset.pin = String(pin.id);
    if (selectedPin === pin.id) li.className = 'selected';
    const title = document.createElement('div');
    title.className = 'row';
    const name = document.createElement('strong');
    name.textContent = pin.joint;
    const res = document.createElement('span');
    const bad = pin.residual_percent > 0.1 || pin.orientation_error_degrees > 1;
    res.className = bad ? 'residual bad' : 'residual';
    res.textContent = `residual ${pin.residual_percent.toFixed(3)}%` +
      (pin.orientation ? `, ${pin.orientation_error_degrees.toFixed(2)}°` : '');
    const del = document.createElement('button');
    del.textContent = 'Remove';
    del.addEventListener('click', (ev) => {
      ev.stopPropagation();
      edit('DELETE', `/pins/${pin.id}`);
    });
    title.append(name, res, del);
    const frames = document.createElement('div');
    frames.className = 'row';
    const first = numberInput(pin.frames[0]);
    // The panel shows the first and the last frame; the API's ranges
    // are end-exclusive.
    const last = numberInput(pin.frames[1] - 1);
    const setFrames = () => {
      const a = Number(first.value);
      const b = Number(last.value);
      edit('PUT', `/pins/${pin.id}`, pinBody(pin, { frames: [a, b + 1] })).catch(() => renderPanel());
    };
    first.addEventListener('change', setFrames);
    last.addEventListener('change', setFrames);
    frames.append('frames', first, 'to', last);
    const holds = document.createElement('div');
    holds.className = 'row';
    const pos = checkbox(pin.position !== null, 'position');
    const ori = checkbox(pin.orientation !== null, 'orientation');
    const setHolds = async () => {
      const wantPos = pos.input.checked;
      const wantOri = ori.input.checked;
      let j = null;
      if ((wantPos && !pin.position) || (wantOri && !pin.orientation)) {
        j = await serial(() => sessionCall('GET', `/joints?frame=${pin.frames[0]}`));
      }
      const jj = j ? j.joints[pin.joint_index] : null;
      edit('PUT', `/pins/${pin.id}`, pinBody(pin, {
        position: wantPos ? pin.position || jj.position : null,
        orientation: wantOri ? pin.orientation || jj.orientation : null,
      })).catch(() => renderPanel());
    };
    pos.input.addEventListener('change', setHolds);
    ori.input.addEventListener('change', setHolds);
    holds.append(pos.label, ori.label);
    li.append(title, frames, holds);
    li.addEventListener('click', () => {
      selectedPin = pin.id;
      setFrame(pin.frames[0]);
      renderPanel();
    });
    return li;
  }

  function numberInput(v) {
    const i = document.createElement('input');
    i.type = 'number';
    i.min = '0';
    i.max = String(E.clip.frames - 1);
    i.value = String(v);
    i.addEventListener('click', (ev) => ev.stopPropagation());
    return i;
  }

  function checkbox(on, text) {
    const label = document.createElement('label');
    const input = document.createElement('input');
    input.type = 'checkbox';
    input.checked = on;
    label.append(input, ` ${text}`);
    label.addEventListener('click', (ev) => ev.stopPropagation());
    return { label, input };
  }

  // ---- interaction --------------------------------------------------
  function setFrame(f) {
    E.frame = Math.max(0, Math.min(E.clip.frames - 1, Math.round(f)));
    follow();
    draw();
    drawTimeline();
  }
  E.setFrame = setFrame;

  E.screenOf = (i) => {
    const B = basis();
    const p = project(B, pointAt(points || E.clip.original, E.frame, i));
    if (!p) return null;
    const r = view.getBoundingClientRect();
    return { x: r.left + p.x, y: r.top + p.y };
  };

  function local(ev) {
    const r = view.getBoundingClientRect();
    return { x: ev.clientX - r.left, y: ev.clientY - r.top };
  }

  function pick(m) {
    const B = basis();
    let best = -1;
    let bestD = 14;
    for (let j = 0; j < E.clip.joints.length; j++) {
      const p = project(B, pointAt(points || E.clip.original, E.frame, j));
      if (!p) continue;
      const d = Math.hypot(p.x - m.x, p.y - m.y);
      if (d < bestD) {
        bestD = d;
        best = j;
      }
    }
    return best;
  }

  // Live drag: one request in flight; the newest target goes next.
  function pump() {
    if (!drag || drag.sending) return;
    if (!drag.dirty) {
      if (drag.released) drag = null;
      return;
    }
    const d = drag;
    d.dirty = false;
    d.sending = true;
    const body = {
      joint: d.joint,
      frames: d.frames,
      position: d.target,
      orientation: d.orientation,
    };
    // The first request of a drag is an undo step; the moves after it
    // merge into that step.
    const merge = d.sent ? '?merge=1' : '';
    d.sent = true;
    const p = d.pinId === null ? edit('POST', '/pins', body) : edit('PUT', `/pins/${d.pinId}${merge}`, body);
    p.then(() => {
      if (d.pinId === null) d.pinId = E.state.pin;
      selectedPin = d.pinId;
    })
      .catch(() => {})
      .finally(() => {
        d.sending = false;
        pump();
      });
  }

  view.addEventListener('pointerdown', (ev) => {
    if (!E.ready) return;
    view.setPointerCapture(ev.pointerId);
    const m = local(ev);
    const j = ev.button === 0 && !ev.shiftKey ? pick(m) : -1;
    if (j >= 0) {
      playing = false;
      $('play').textContent = 'Play';
      // A pin of this joint over this frame is moved (its range kept);
      // otherwise the drag adds a pin at this frame.
      const existing = E.state.pins.find(
        (p) => p.joint_index === j && p.frames[0] <= E.frame && E.frame < p.frames[1] && p.position,
      );
      const p0 = pointAt(points || E.clip.original, E.frame, j);
      drag = {
        joint: j,
        frames: existing ? existing.frames.slice() : [E.frame, E.frame + 1],
        pinId: existing ? existing.id : null,
        orientation: existing ? existing.orientation : null,
        plane: p0,
        target: null,
        dirty: false,
        released: false,
        sending: false,
        sent: false,
      };
    } else {
      orbit = { x: m.x, y: m.y, pan: ev.shiftKey || ev.button !== 0 };
    }
  });

  view.addEventListener('pointermove', (ev) => {
    if (!E.ready) return;
    const m = local(ev);
    if (drag && !drag.released) {
      drag.target = unproject(basis(), m.x, m.y, drag.plane);
      drag.dirty = true;
      draw();
      pump();
    } else if (orbit) {
      const dx = m.x - orbit.x;
      const dy = m.y - orbit.y;
      orbit.x = m.x;
      orbit.y = m.y;
      if (orbit.pan) {
        const B = basis();
        const s = cam.dist / B.focal;
        cam.pan = add(cam.pan, add(mul(B.r, -dx * s), mul(B.u, dy * s)));
        follow();
      } else {
        cam.yaw -= dx * 0.01;
        cam.pitch = Math.max(-1.4, Math.min(1.4, cam.pitch + dy * 0.01));
      }
      draw();
    } else {
      const h = pick(m);
      if (h !== hover) {
        hover = h;
        draw();
      }
    }
  });

  const release = () => {
    if (drag) {
      drag.released = true;
      pump();
    }
    orbit = null;
  };
  view.addEventListener('pointerup', release);
  view.addEventListener('pointercancel', release);
  view.addEventListener('contextmenu', (ev) => ev.preventDefault());
  view.addEventListener(
    'wheel',
    (ev) => {
      ev.preventDefault();
      cam.dist *= Math.exp(ev.deltaY * 0.001);
      draw();
    },
    { passive: false },
  );

  function scrub(ev) {
    const r = timeline.getBoundingClientRect();
    const t = (ev.clientX - r.left - LABELS) / Math.max(1, r.width - LABELS - 4);
    setFrame(t * (E.clip.frames - 1));
  }
  let scrubbing = false;
  timeline.addEventListener('pointerdown', (ev) => {
    if (!E.ready) return;
    scrubbing = true;
    timeline.setPointerCapture(ev.pointerId);
    scrub(ev);
  });
  timeline.addEventListener('pointermove', (ev) => scrubbing && scrub(ev));
  timeline.addEventListener('pointerup', () => (scrubbing = false));

  function togglePlay() {
    playing = !playing;
    $('play').textContent = playing ? 'Pause' : 'Play';
    lastTick = performance.now();
    playClock = E.frame * E.clip.frame_time;
    if (playing) requestAnimationFrame(tick);
  }
  function tick(now) {
    if (!playing) return;
    playClock += (now - lastTick) / 1000;
    lastTick = now;
    const n = E.clip.frames;
    const f = Math.floor(playClock / E.clip.frame_time) % n;
    if (f !== E.frame) setFrame(f);
    requestAnimationFrame(tick);
  }
  $('play').addEventListener('click', togglePlay);

  $('undo').addEventListener('click', () => edit('POST', '/undo').catch(() => {}));
  $('redo').addEventListener('click', () => edit('POST', '/redo').catch(() => {}));
  $('save').addEventListener('click', () =>
    serial(() => sessionCall('POST', '/save'))
      .then((r) => {
        $('status').textContent = `saved ${r.saved}`;
      })
      .catch(showError),
  );
  $('spacing').addEventListener('change', () => {
    const v = SPACINGS[Number($('spacing').value)];
    $('spacing-out').textContent = String(v);
    edit('PUT', '/options', { coarsest_spacing: v }).catch(() => {});
  });
  $('spacing').addEventListener('input', () => {
    $('spacing-out').textContent = String(SPACINGS[Number($('spacing').value)]);
  });
  $('levels').addEventListener('change', () =>
    edit('PUT', '/options', { levels: Number($('levels').value) }).catch(() => renderPanel()),
  );
  $('hold-feet').addEventListener('change', () =>
    edit('PUT', '/options', { hold_feet: $('hold-feet').checked }).catch(() => {}),
  );
  $('exact').addEventListener('change', () =>
    edit('PUT', '/options', { exact: $('exact').checked }).catch(() => {}),
  );

  document.addEventListener('keydown', (ev) => {
    if (!E.ready || ev.target instanceof HTMLInputElement) return;
    const mod = ev.ctrlKey || ev.metaKey;
    if (mod && ev.key.toLowerCase() === 'z') {
      ev.preventDefault();
      edit('POST', ev.shiftKey ? '/redo' : '/undo').catch(() => {});
    } else if (mod && ev.key.toLowerCase() === 'y') {
      ev.preventDefault();
      edit('POST', '/redo').catch(() => {});
    } else if (ev.key === ' ') {
      ev.preventDefault();
      togglePlay();
    } else if (ev.key === 'ArrowRight') {
      setFrame(E.frame + 1);
    } else if (ev.key === 'ArrowLeft') {
      setFrame(E.frame - 1);
    }
  });
  // Closing the tab closes its session, so it holds no memory on the
  // server (a session with unsaved edits is otherwise kept for a day).
  window.addEventListener('pagehide', (ev) => {
    if (ev.persisted || !E.state) return;
    fetch(`/api/sessions/${E.state.session}`, { method: 'DELETE', headers: HEADERS, keepalive: true }).catch(() => {});
  });
  window.addEventListener('resize', () => {
    draw();
    drawTimeline();
  });

  // ---- start --------------------------------------------------------
  (async () => {
    try {
      E.clip = await api('GET', '/api/clip');
      $('clip-name').textContent = `${E.clip.name} · ${E.clip.frames} frames · ${E.clip.joints.length} joints`;
      $('save').hidden = !E.clip.can_save;
      frameTo();
      try {
        const r = await api('GET', '/api/robot');
        E.robotModel = r.model;
        $('robot-name').textContent = `(${r.model})`;
        $('robot-row').hidden = false;
        $('robot').addEventListener('change', () => {
          refreshRobot();
          draw();
        });
      } catch (e) {
        // No --robot: the box stays hidden.
      }
      const s = await serial(() => api('POST', '/api/sessions'));
      applyState(s);
      E.ready = true;
    } catch (e) {
      showError(e);
    }
  })();
})();
