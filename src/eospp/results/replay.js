// eospp replay: draws one run from the JSON block #eospp-data on a 2D canvas.
// Plain canvas calls, one path per kind of mark (all UAV dots in one fill, all trails in one
// stroke), so 1,000 UAVs cost a few thousand path segments a frame and no library is needed.
// A 3D run is projected on two of its axes (U across, V up; the top view x-y by default, or
// a side view x-z / y-z): each UAV is filled by the hidden axis W (its height in the top
// view) in one path per palette colour, buildings are their footprints (top) or rectangles.
// Over 600 lines on purpose: the page inlines this one script (its SHA-256 hash is the
// page's Content-Security-Policy), and its drawing, text and input handlers share one
// closure's state (the step shown, the view's axes, the canvas scale). Split across files,
// they would share that state through globals or need a bundler; the page uses neither.
"use strict";
(function () {
  const D = JSON.parse(document.getElementById("eospp-data").textContent);
  const T = D.steps, N = D.n, M = D.m;
  const TRAIL = D.trail;              // steps of trail behind each UAV
  const THUMB = 14;                   // px, the slider thumb's width (replay.css)
  const DIM = D.dimension || 2;       // 2D pages carry no "dimension" (data version 1)
  const P = Float64Array.from(D.positions, (v) => v / D.scale);   // (T+1, N, DIM), m
  const O = Float64Array.from(D.obstacles, (v) => v / D.scale);   // (T+1, M, DIM), m
  const Q = Float64Array.from(D.targets, (v) => v / D.scale);     // (K·N, DIM), m
  const C = DIM === 3 ? D.c : 0;      // static vertical cylinders (buildings), 3D only
  const CC = Float64Array.from(C ? D.cylinder_centers : [], (v) => v / D.scale);  // (C, 2), m
  const CZ = Float64Array.from(C ? D.cylinder_z : [], (v) => v / D.scale);        // (C, 2), m
  const PALETTE = DIM === 3 ? D.palette : [];   // the hidden axis' colours, low to high
  // lights (a show with colours): per UAV [sample, r, g, b, ...] keyframes, linear between;
  // the target points' colours, 3 a point (-1: none)
  const LIGHTS = D.lights || null, TC = D.target_colors || null;
  const AXIS = "xyz";
  // the view's axes: U across, V up, W hidden (the UAVs' colour in 3D; -1 in 2D)
  let U = 0, V = 1, W = DIM === 3 ? 2 : -1;
  let U0, U1, V0, V1, W0, W1;
  function setAxes(name) {   // "xy" (top), "xz" or "yz" (side)
    [U, V] = [AXIS.indexOf(name[0]), AXIS.indexOf(name[1])];
    W = DIM === 3 ? 3 - U - V : -1;
    [[U0, U1], [V0, V1]] = [D.bounds[U], D.bounds[V]];
    [W0, W1] = W >= 0 ? D.bounds[W] : [0, 1];
  }
  setAxes("xy");
  const violated = new Uint8Array(Math.max(T, 1));                // step t -> t+1 unsafe
  for (const t of D.violations) violated[t] = 1;

  const $ = (id) => document.getElementById(id);
  const map = $("map"), ctx = map.getContext("2d");
  const curve = $("anytime"), cctx = curve.getContext("2d");
  const marks = $("marks"), mctx = marks.getContext("2d");
  const slider = $("slider"), playBtn = $("play"), speedSel = $("speed"), tip = $("tip");
  const showTrails = $("trails"), showMargins = $("margins"), showCurve = $("curve");
  const colorbar = $("colorbar"), projection = $("projection");

  // view: world (m, v up) -> CSS pixels (y down): px = ox + (u - U0) s, py = oy + (V1 - v) s
  const view = { s: 1, ox: 0, oy: 0, w: 1, h: 1, dpr: 1 };
  const sx = (u) => view.ox + (u - U0) * view.s, sy = (v) => view.oy + (V1 - v) * view.s;
  const bg = document.createElement("canvas");   // bounds, grid and targets: drawn on resize
  const drawnPx = new Float64Array(2 * N);        // the pixel centres of the last frame's UAVs
  const drawnColour = new Int16Array(N).fill(-1); // their palette colours (-1: grey, or 2D)
  let t = 0;                                      // the shown time, in steps (fractional in play)
  let playing = false, lastNow = null, selected = -1, hover = -1;
  const frameTimes = [], drawTimes = [];

  function rowAt(changes, k) {   // the row in force at step k of a [[step, row], ...] list
    let row = changes[0][1];
    for (const [s, r] of changes) { if (s > k) break; row = r; }
    return row;
  }
  const fmt = (v, d) => (v === null || !Number.isFinite(v) ? "—" : v.toFixed(d));
  const stepOf = () => Math.min(Math.floor(t + 1e-9), T);

  function sizeCanvas(c, c2d, w, h) {
    c.width = Math.max(1, Math.round(w * view.dpr));
    c.height = Math.max(1, Math.round(h * view.dpr));
    c2d.setTransform(view.dpr, 0, 0, view.dpr, 0, 0);
  }

  function layout() {
    $("side").classList.toggle("hidden", !showCurve.checked);
    view.dpr = window.devicePixelRatio || 1;
    const wrap = $("mapwrap");
    view.w = Math.max(50, wrap.clientWidth);
    view.h = Math.max(50, wrap.clientHeight);
    sizeCanvas(map, ctx, view.w, view.h);
    const pad = 28, right = DIM === 3 ? pad + 70 : pad;   // 3D: room for the colour bar
    view.s = Math.min((view.w - pad - right) / (U1 - U0), (view.h - 2 * pad) / (V1 - V0));
    view.ox = pad + (view.w - pad - right - view.s * (U1 - U0)) / 2;
    view.oy = (view.h - view.s * (V1 - V0)) / 2;
    drawBackground();
    colorbar.style.left = `${Math.min(view.w - 70, view.ox + view.s * (U1 - U0) + 16)}px`;
    drawColorbar();
    drawMarks();
    drawCurve();
    render();
  }

  function niceStep(span) {
    const raw = span / 6, p = Math.pow(10, Math.floor(Math.log10(raw)));
    return [1, 2, 5, 10].map((m) => m * p).find((v) => v >= raw);
  }

  function drawBackground() {
    sizeCanvas(bg, bg.getContext("2d"), view.w, view.h);
    const g = bg.getContext("2d"), s = view.s, ox = view.ox, oy = view.oy;
    g.fillStyle = "#fafafa"; g.fillRect(0, 0, view.w, view.h);
    g.fillStyle = "#fff"; g.fillRect(ox, oy, s * (U1 - U0), s * (V1 - V0));
    const step = niceStep(Math.max(U1 - U0, V1 - V0));
    g.strokeStyle = "#eceff3"; g.lineWidth = 1; g.beginPath();
    g.fillStyle = "#888"; g.font = "10px system-ui, sans-serif";
    for (let u = Math.ceil(U0 / step) * step; u <= U1 + 1e-9; u += step) {
      const px = sx(u);
      g.moveTo(px, oy); g.lineTo(px, oy + s * (V1 - V0));
      g.textAlign = "center"; g.fillText(String(+u.toFixed(6)), px, oy + s * (V1 - V0) + 12);
    }
    for (let v = Math.ceil(V0 / step) * step; v <= V1 + 1e-9; v += step) {
      const py = sy(v);
      g.moveTo(ox, py); g.lineTo(ox + s * (U1 - U0), py);
      g.textAlign = "right"; g.fillText(String(+v.toFixed(6)), ox - 4, py + 3);
    }
    g.stroke();
    g.strokeStyle = "#999"; g.strokeRect(ox, oy, s * (U1 - U0), s * (V1 - V0));
    g.textAlign = "right";
    g.fillText(`${AXIS[U]}, ${AXIS[V]} in m`, ox + s * (U1 - U0), oy + s * (V1 - V0) + 24);
  }

  // the targets of the leg being flown (those the flying UAVs are assigned to at step k): a
  // ring of the arrival tolerance (at least 2 px), in the target's colour when it has one
  function drawTargets(c, k) {
    const rt = Math.max(2, D.arrival_tolerance * view.s), rows = rowAt(D.assignment, k);
    const byColour = new Map();
    for (const j of rows) {
      if (j < 0) continue;
      const key = TC && TC[3 * j] >= 0 ? `rgb(${TC[3 * j]}, ${TC[3 * j + 1]}, ${TC[3 * j + 2]})`
        : "#2ca02c";
      if (!byColour.has(key)) byColour.set(key, []);
      byColour.get(key).push(j);
    }
    c.lineWidth = 1;
    for (const [colour, js] of byColour) {
      c.strokeStyle = colour; c.beginPath();
      for (const j of js) {
        const px = sx(Q[DIM * j + U]), py = sy(Q[DIM * j + V]);
        c.moveTo(px + rt, py); c.arc(px, py, rt, 0, 2 * Math.PI);
      }
      c.stroke();
    }
  }

  // a UAV's light at time tt (in steps): linear between its keyframes
  function lightOf(i, tt) {
    const key = LIGHTS[i];
    let a = 0;
    while (a + 4 < key.length && key[a + 4] <= tt) a += 4;
    if (a + 4 >= key.length || tt <= key[a]) return [key[a + 1], key[a + 2], key[a + 3]];
    const w = (tt - key[a]) / (key[a + 4] - key[a]);
    return [1, 2, 3].map((c) => Math.round(key[a + c] + w * (key[a + 4 + c] - key[a + c])));
  }

  // 3D: the colour scale of the hidden axis W (the height z in the top view)
  const colourOf = (w) => Math.max(0, Math.min(PALETTE.length - 1,
    Math.floor(((w - W0) / (W1 - W0)) * PALETTE.length)));
  function drawColorbar() {
    colorbar.hidden = DIM !== 3 || LIGHTS !== null;
    if (DIM !== 3) return;
    const w = colorbar.clientWidth, h = colorbar.clientHeight, g = colorbar.getContext("2d");
    sizeCanvas(colorbar, g, w, h);
    g.clearRect(0, 0, w, h);
    const top = 26, bottom = h - 8, bar = 14, K = PALETTE.length;
    for (let k = 0; k < K; k++) {   // colour k spans [W0 + k/K, W0 + (k+1)/K] of the range
      g.fillStyle = PALETTE[k];
      const y1 = bottom - ((k + 1) / K) * (bottom - top), y0 = bottom - (k / K) * (bottom - top);
      g.fillRect(0, y1, bar, y0 - y1 + 0.5);
    }
    g.strokeStyle = "#999"; g.lineWidth = 1; g.strokeRect(0.5, top, bar, bottom - top);
    g.fillStyle = "#555"; g.font = "10px system-ui, sans-serif"; g.textAlign = "left";
    for (const f of [0, 0.25, 0.5, 0.75, 1]) {
      const y = bottom - f * (bottom - top);
      g.fillText(String(+(W0 + f * (W1 - W0)).toFixed(2)), bar + 4, y + 3);
    }
    g.fillText(W === 2 ? "height z (m)" : `${AXIS[W]} (m)`, 0, top - 10);
  }

  // 3D: buildings, static; from the top a footprint shaded by its top height (darker is
  // taller) with its z range, from the side a rectangle; the margin is d_obs round the solid
  function drawCylinders(c) {
    const s = view.s, d = D.d_obs, top = W === 2;
    for (let k = 0; k < C; k++) {
      const r = D.cylinder_radii[k], z0 = CZ[2 * k], z1 = CZ[2 * k + 1];
      const grey = Math.round(205 - 125 * Math.max(0, Math.min(1, (z1 - D.bounds[2][0])
        / (D.bounds[2][1] - D.bounds[2][0]))));
      c.fillStyle = `rgba(${grey}, ${grey}, ${grey}, 0.8)`;
      c.strokeStyle = "#ff7f0e"; c.lineWidth = 1;
      if (top) {
        const px = sx(CC[2 * k]), py = sy(CC[2 * k + 1]);
        c.beginPath(); c.arc(px, py, r * s, 0, 2 * Math.PI); c.fill();
        if (showMargins.checked) {
          c.setLineDash([4, 3]); c.beginPath(); c.arc(px, py, (r + d) * s, 0, 2 * Math.PI);
          c.stroke(); c.setLineDash([]);
        }
        c.font = "10px system-ui, sans-serif"; c.textAlign = "center";
        const label = `z ${+z0.toFixed(2)}–${+z1.toFixed(2)} m`;   // when it fits inside
        if (c.measureText(label).width < 2 * r * s - 6) {
          c.fillStyle = grey < 140 ? "#fff" : "#222"; c.fillText(label, px, py + 3);
        }
      } else {
        const a = CC[2 * k + U];   // the axis' coordinate across the view (x or y)
        c.fillRect(sx(a - r), sy(z1), 2 * r * s, (z1 - z0) * s);
        if (showMargins.checked) {
          c.setLineDash([4, 3]); c.beginPath();
          c.roundRect(sx(a - r - d), sy(z1 + d), 2 * (r + d) * s, (z1 - z0 + 2 * d) * s, d * s);
          c.stroke(); c.setLineDash([]);
        }
      }
    }
  }

  function render() {
    const t0 = performance.now();
    const s = view.s, ox = view.ox, oy = view.oy;
    const k0 = Math.min(Math.floor(t), T), k1 = Math.min(k0 + 1, T), f = t - k0;
    const c = ctx;
    c.setTransform(view.dpr, 0, 0, view.dpr, 0, 0);
    c.drawImage(bg, 0, 0, view.w, view.h);
    drawCylinders(c);
    drawTargets(c, k0);
    // obstacles: disk (a sphere's outline in 3D), and the clearance ring r + d_obs (a margin)
    for (let m = 0; m < M; m++) {
      const a = (k0 * M + m) * DIM, b = (k1 * M + m) * DIM;
      const px = sx(O[a + U] + f * (O[b + U] - O[a + U]));
      const py = sy(O[a + V] + f * (O[b + V] - O[a + V]));
      c.fillStyle = "rgba(80, 80, 80, 0.55)"; c.beginPath();
      c.arc(px, py, D.radii[m] * s, 0, 2 * Math.PI); c.fill();
      if (showMargins.checked) {
        c.strokeStyle = "#ff7f0e"; c.setLineDash([4, 3]); c.beginPath();
        c.arc(px, py, (D.radii[m] + D.d_obs) * s, 0, 2 * Math.PI); c.stroke(); c.setLineDash([]);
      }
    }
    // UAV pixel centres: interpolated between steps k0 and k1 (exactly step k0 when f = 0)
    const active = rowAt(D.active, k0);
    for (let i = 0; i < N; i++) {
      const a = (k0 * N + i) * DIM, b = (k1 * N + i) * DIM;
      drawnPx[2 * i] = sx(P[a + U] + f * (P[b + U] - P[a + U]));
      drawnPx[2 * i + 1] = sy(P[a + V] + f * (P[b + V] - P[a + V]));
      drawnColour[i] = W >= 0 && active[i] && !LIGHTS ? colourOf(P[a + W] + f * (P[b + W] - P[a + W])) : -1;
    }
    if (showTrails.checked && k0 > 0) {
      const first = Math.max(0, k0 - TRAIL);
      c.strokeStyle = "rgba(31, 119, 180, 0.35)"; c.lineWidth = 1; c.beginPath();
      for (let i = 0; i < N; i++) {
        let a = (first * N + i) * DIM;
        c.moveTo(sx(P[a + U]), sy(P[a + V]));
        for (let k = first + 1; k <= k0; k++) {
          a = (k * N + i) * DIM;
          c.lineTo(sx(P[a + U]), sy(P[a + V]));
        }
        c.lineTo(drawnPx[2 * i], drawnPx[2 * i + 1]);
      }
      c.stroke();
    }
    if (showMargins.checked) {   // d_uav / 2 around each UAV: two rings overlap = too close
      const rm = (D.d_uav / 2) * s;
      c.strokeStyle = "rgba(31, 119, 180, 0.45)"; c.lineWidth = 1; c.beginPath();
      for (let i = 0; i < N; i++) {
        c.moveTo(drawnPx[2 * i] + rm, drawnPx[2 * i + 1]);
        c.arc(drawnPx[2 * i], drawnPx[2 * i + 1], rm, 0, 2 * Math.PI);
      }
      c.stroke();
    }
    const rd = Math.max(1.8, 0.25 * s);
    const dot = (i) => {
      c.moveTo(drawnPx[2 * i] + rd, drawnPx[2 * i + 1]);
      c.arc(drawnPx[2 * i], drawnPx[2 * i + 1], rd, 0, 2 * Math.PI);
    };
    if (LIGHTS) {   // a show: each flying UAV in its light, one path per colour in use
      const byColour = new Map();
      for (let i = 0; i < N; i++) {
        if (!active[i]) continue;
        const key = `rgb(${lightOf(i, t).join(", ")})`;
        if (!byColour.has(key)) byColour.set(key, []);
        byColour.get(key).push(i);
      }
      for (const [colour, is] of byColour) {
        c.fillStyle = colour; c.beginPath();
        for (const i of is) dot(i);
        c.fill();
      }
      c.strokeStyle = "rgba(0, 0, 0, 0.6)"; c.lineWidth = 0.5; c.beginPath();
      for (let i = 0; i < N; i++) if (active[i]) dot(i);
      c.stroke();
    }
    for (const on of [1, 0]) {
      if (on && (W >= 0 || LIGHTS)) continue;   // filled by colour (3D) or light (a show)
      c.fillStyle = on ? "#1f77b4" : "#9a9a9a"; c.beginPath();
      for (let i = 0; i < N; i++) if (active[i] === on) dot(i);
      c.fill();
    }
    if (W >= 0) {   // one path per palette colour in use, a thin outline for every UAV
      const used = new Uint8Array(PALETTE.length);
      for (let i = 0; i < N; i++) if (drawnColour[i] >= 0) used[drawnColour[i]] = 1;
      for (let k = 0; k < PALETTE.length; k++) {
        if (!used[k]) continue;
        c.fillStyle = PALETTE[k]; c.beginPath();
        for (let i = 0; i < N; i++) if (drawnColour[i] === k) dot(i);
        c.fill();
      }
      c.strokeStyle = "rgba(0, 0, 0, 0.6)"; c.lineWidth = 0.5; c.beginPath();
      for (let i = 0; i < N; i++) if (active[i]) dot(i);
      c.stroke();
    }
    for (const [i, colour] of [[hover, "#555"], [selected, "#d62728"]]) {
      if (i < 0) continue;
      const j = rowAt(D.assignment, k0)[i];
      c.strokeStyle = colour; c.lineWidth = 1.5;
      if (j >= 0) {
        c.setLineDash([3, 3]); c.beginPath(); c.moveTo(drawnPx[2 * i], drawnPx[2 * i + 1]);
        c.lineTo(sx(Q[DIM * j + U]), sy(Q[DIM * j + V])); c.stroke();
        c.setLineDash([]);
      }
      c.beginPath(); c.arc(drawnPx[2 * i], drawnPx[2 * i + 1], rd + 4, 0, 2 * Math.PI); c.stroke();
    }
    if (k0 < T && violated[k0]) {
      c.strokeStyle = "#d62728"; c.lineWidth = 3;
      c.strokeRect(ox - 2, oy - 2, s * (U1 - U0) + 4, s * (V1 - V0) + 4);
      c.fillStyle = "#d62728"; c.font = "bold 12px system-ui, sans-serif"; c.textAlign = "left";
      c.fillText(violationText(k0), ox + 4, oy - 8);
    }
    drawCurveMarker();
    updateText();
    drawTimes.push(performance.now() - t0);
    if (drawTimes.length > 240) drawTimes.shift();
  }

  function violationText(k) {
    const parts = [];
    if (D.min_separation[k] !== null && D.min_separation[k] < D.d_uav) {
      parts.push(`separation ${fmt(D.min_separation[k], 2)} m < d_uav ${D.d_uav} m`);
    }
    if (D.min_clearance[k] !== null && D.min_clearance[k] < D.d_obs) {
      parts.push(`clearance ${fmt(D.min_clearance[k], 2)} m < d_obs ${D.d_obs} m`);
    }
    return `safety violation on step ${k}→${k + 1}: ` + parts.join(", ");
  }

  const point = (a, k) => Array.from(a.subarray(DIM * k, DIM * (k + 1)));   // row k, m
  const coords = (p) => p.map((v) => v.toFixed(2)).join(", ");
  function describe(i) {   // the tooltip of UAV i at the shown step
    const k = stepOf(), j = Math.min(k, T - 1);
    const p = point(P, k * N + i);
    const lines = [`UAV ${i}${rowAt(D.active, k)[i] ? "" : " (dropped out)"} · step ${k}`,
      `position  (${coords(p)}) m`];
    if (j >= 0) {
      const a = point(P, j * N + i), b = point(P, (j + 1) * N + i);
      const v = Math.hypot(...b.map((bv, d) => bv - a[d])) / D.tau;
      const deg = ((D.headings[j * N + i] * 180) / Math.PI + 360) % 360;
      lines.push(`speed     ${v.toFixed(2)} m/s executed ${j}→${j + 1}`,
        "          (Δp / τ, wind included)",
        `heading   ${deg.toFixed(1)}° commanded at ${j}`,
        "          (ccw from +x)");
      if (DIM === 3) {
        const e = D.elevations.length ? D.elevations[j * N + i] : null;
        lines.push(`elevation ${e === null ? "—" : `${((e * 180) / Math.PI).toFixed(1)}°`}`
          + ` commanded at ${j}`, "          (up from level)",
          `climb     ${((b[2] - a[2]) / D.tau).toFixed(2)} m/s executed ${j}→${j + 1}`);
      }
      lines.push(`level     ${D.levels[j * N + i]} commanded at ${j}`);
    }
    const tj = rowAt(D.assignment, k)[i];
    if (tj >= 0) {
      const q = point(Q, tj);
      const d = Math.hypot(...q.map((qv, c) => qv - p[c]));
      lines.push(`target    #${tj} (${coords(q)}) m`,
        `distance  ${d.toFixed(2)} m to target`);
    } else {
      lines.push("target    none");
    }
    return lines.join("\n");
  }

  function updateText() {
    const k = stepOf();
    $("steplabel").textContent = `step ${k} / ${T} · t = ${(k * D.tau).toFixed(1)} s`;
    if (+slider.value !== k) slider.value = String(k);
    $("details").textContent = selected >= 0 ? describe(selected)
      : "Hover a UAV for a look, click it to follow it.\n"
      + "Wheel: zoom · drag: pan · double-click: fit.\nSpace: play/pause · ← →: step.";
    if (hover >= 0 && !tip.hidden) tip.textContent = describe(hover);
  }

  // timeline marks: step interval t -> t+1 of a violation, under the slider thumb's track
  function thumbX(k, width) { return THUMB / 2 + (T > 0 ? k / T : 0) * (width - THUMB); }
  function drawMarks() {
    const w = marks.clientWidth, h = marks.clientHeight;
    sizeCanvas(marks, mctx, w, h);
    mctx.clearRect(0, 0, w, h);
    mctx.fillStyle = "#d62728";
    for (const k of D.violations) {
      const a = thumbX(k, w), b = thumbX(k + 1, w);
      mctx.fillRect(a, 0, Math.max(2, b - a), h);
    }
  }

  // the anytime curve: sum of distances to targets after each step (paper Fig. 3-4)
  const curveBox = { l: 44, r: 14, t: 18, b: 24, w: 1, h: 1, ymax: 1 };
  const curveBg = document.createElement("canvas");
  const cx = (k) => curveBox.l + (T > 0 ? k / T : 0) * (curveBox.w - curveBox.l - curveBox.r);
  function drawCurve() {
    if (!showCurve.checked) return;
    const w = curve.clientWidth, h = curve.clientHeight, b = curveBox;
    b.w = w; b.h = h;
    sizeCanvas(curve, cctx, w, h);
    sizeCanvas(curveBg, curveBg.getContext("2d"), w, h);
    const g = curveBg.getContext("2d");
    g.fillStyle = "#fff"; g.fillRect(0, 0, w, h);
    const vals = D.sum_distance.filter((v) => v !== null);
    b.ymax = Math.max(1e-9, ...vals, 0);
    const cy = (v) => h - b.b - (v / b.ymax) * (h - b.t - b.b);
    g.strokeStyle = "#999"; g.lineWidth = 1;
    g.strokeRect(b.l, b.t, w - b.l - b.r, h - b.t - b.b);
    g.fillStyle = "#555"; g.font = "10px system-ui, sans-serif";
    g.textAlign = "right"; g.fillText(b.ymax.toFixed(0), b.l - 3, b.t + 8);
    g.fillText("0", b.l - 3, h - b.b);
    g.textAlign = "center"; g.fillText("0", cx(0), h - b.b + 12);
    g.fillText(String(T), cx(T), h - b.b + 12); g.fillText("step", (b.l + w - b.r) / 2, h - 4);
    g.textAlign = "left"; g.fillText("sum of distances to targets (m)", b.l, b.t - 6);
    g.fillStyle = "#d62728";
    for (const k of D.violations) g.fillRect(cx(k), h - b.b - 4, Math.max(2, cx(k + 1) - cx(k)), 4);
    g.strokeStyle = "#1f77b4"; g.lineWidth = 1.5; g.beginPath();
    D.sum_distance.forEach((v, k) => {   // sum_distance[k] is measured at step k + 1
      if (v === null) return;
      if (k === 0) g.moveTo(cx(k + 1), cy(v)); else g.lineTo(cx(k + 1), cy(v));
    });
    g.stroke();
    drawCurveMarker();
  }
  function drawCurveMarker() {
    if (!showCurve.checked) return;
    const b = curveBox, x = cx(t);
    cctx.drawImage(curveBg, 0, 0, b.w, b.h);
    cctx.strokeStyle = "#d62728"; cctx.lineWidth = 1; cctx.beginPath();
    cctx.moveTo(x, b.t); cctx.lineTo(x, b.h - b.b); cctx.stroke();
    const k = stepOf();
    if (k >= 1 && D.sum_distance[k - 1] !== null) {
      cctx.fillStyle = "#d62728"; cctx.textAlign = x > b.w / 2 ? "right" : "left";
      cctx.fillText(`${D.sum_distance[k - 1].toFixed(1)} m`, x + (x > b.w / 2 ? -4 : 4), b.t + 12);
    }
  }

  // playback: the shown time advances by speed * elapsed / tau steps each animation frame
  function frame(now) {
    if (!playing) { lastNow = null; return; }
    if (lastNow !== null) t = Math.min(T, t + ((now - lastNow) / 1000) * (+speedSel.value) / D.tau);
    lastNow = now;
    frameTimes.push(now);
    if (frameTimes.length > 240) frameTimes.shift();
    render();
    if (t >= T) { setPlaying(false); return; }
    requestAnimationFrame(frame);
  }
  function setPlaying(on) {
    if (on && t >= T) t = 0;
    playing = on && T > 0;
    playBtn.textContent = playing ? "Pause" : "Play";
    if (playing) { lastNow = null; frameTimes.length = 0; requestAnimationFrame(frame); }
  }
  function setStep(k) {
    t = Math.max(0, Math.min(T, Math.round(+k)));
    render();
  }
  function fps() {   // animation frames drawn per second over the last (up to) 240 frames
    const n = frameTimes.length;
    return n < 2 ? 0 : ((n - 1) * 1000) / (frameTimes[n - 1] - frameTimes[0]);
  }
  setInterval(() => { if (playing) $("fps").textContent = `${fps().toFixed(0)} fps`; }, 500);

  // picking: the nearest drawn UAV within a few pixels of the pointer
  function pick(ev) {
    const r = map.getBoundingClientRect(), mx = ev.clientX - r.left, my = ev.clientY - r.top;
    let best = -1, bestD = Math.max(8, (D.d_uav / 2) * view.s) ** 2;
    for (let i = 0; i < N; i++) {
      const d = (drawnPx[2 * i] - mx) ** 2 + (drawnPx[2 * i + 1] - my) ** 2;
      if (d < bestD) { bestD = d; best = i; }
    }
    return [best, mx, my];
  }
  // 3D: the obstacle under the pointer, its description or "" (a sphere where it is at the
  // shown step, drawn last so looked up first; a building by its footprint or its side)
  function describeObstacle(mx, my) {
    if (DIM !== 3) return "";
    const u = U0 + (mx - view.ox) / view.s, v = V1 - (my - view.oy) / view.s, k = stepOf();
    for (let m = M - 1; m >= 0; m--) {
      const c = point(O, k * M + m);
      if (Math.hypot(u - c[U], v - c[V]) <= D.radii[m]) {
        return [`sphere ${m} · step ${k}`, `centre    (${coords(c)}) m`,
          `radius    ${D.radii[m].toFixed(2)} m`, `clearance d_obs ${D.d_obs} m`].join("\n");
      }
    }
    for (let b = C - 1; b >= 0; b--) {
      const r = D.cylinder_radii[b], z0 = CZ[2 * b], z1 = CZ[2 * b + 1];
      if (W === 2 ? Math.hypot(u - CC[2 * b], v - CC[2 * b + 1]) <= r
        : Math.abs(u - CC[2 * b + U]) <= r && v >= z0 && v <= z1) {
        return [`building ${b} (a vertical cylinder)`,
          `axis      (${coords([CC[2 * b], CC[2 * b + 1]])}) m`,
          `radius    ${r.toFixed(2)} m`, `z         ${z0.toFixed(2)}–${z1.toFixed(2)} m`,
          `clearance d_obs ${D.d_obs} m`].join("\n");
      }
    }
    return "";
  }
  // zoom (wheel, about the pointer), pan (drag) and fit (double-click) change only the view
  let drag = null;
  map.addEventListener("wheel", (ev) => {
    ev.preventDefault();
    const r = map.getBoundingClientRect(), mx = ev.clientX - r.left, my = ev.clientY - r.top;
    const wu = U0 + (mx - view.ox) / view.s, wv = V1 - (my - view.oy) / view.s;
    view.s *= Math.exp(-ev.deltaY * 0.0015);
    view.ox = mx - (wu - U0) * view.s;
    view.oy = my - (V1 - wv) * view.s;
    drawBackground(); render();
  }, { passive: false });
  map.addEventListener("mousedown", (ev) => { drag = { x: ev.clientX, y: ev.clientY, moved: false }; });
  window.addEventListener("mouseup", () => { setTimeout(() => { drag = null; }, 0); });
  map.addEventListener("dblclick", () => layout());
  map.addEventListener("mousemove", (ev) => {
    if (drag && ev.buttons & 1) {
      const dx = ev.clientX - drag.x, dy = ev.clientY - drag.y;
      if (drag.moved || Math.abs(dx) + Math.abs(dy) > 3) {
        drag.moved = true; drag.x = ev.clientX; drag.y = ev.clientY;
        view.ox += dx; view.oy += dy;
        drawBackground(); render();
        return;
      }
    }
    const [i, mx, my] = pick(ev);
    hover = i;
    const text = i >= 0 ? describe(i) : describeObstacle(mx, my);
    tip.hidden = !text;
    if (text) {
      tip.textContent = text;
      tip.style.left = `${Math.min(mx + 14, view.w - tip.offsetWidth - 4)}px`;
      tip.style.top = `${Math.min(my + 14, view.h - tip.offsetHeight - 4)}px`;
    }
    if (!playing) render();
  });
  map.addEventListener("mouseleave", () => { hover = -1; tip.hidden = true; if (!playing) render(); });
  map.addEventListener("click", (ev) => {
    if (drag && drag.moved) return;
    selected = pick(ev)[0];
    if (!playing) render();
  });
  curve.addEventListener("click", (ev) => {
    const r = curve.getBoundingClientRect(), b = curveBox;
    setStep(((ev.clientX - r.left - b.l) / (b.w - b.l - b.r)) * T);
  });

  playBtn.addEventListener("click", () => setPlaying(!playing));
  slider.addEventListener("input", () => setStep(slider.value));
  for (const box of [showTrails, showMargins]) box.addEventListener("change", render);
  showCurve.addEventListener("change", layout);
  projection.addEventListener("change", () => { setAxes(projection.value); layout(); });
  window.addEventListener("resize", layout);
  document.addEventListener("keydown", (ev) => {
    const tag = ev.target.tagName;
    if (tag === "SELECT" || (tag === "INPUT" && ev.target.type !== "range")) return;
    if (ev.key === " ") { ev.preventDefault(); setPlaying(!playing); }
    else if (ev.key === "ArrowRight" && ev.target !== slider) setStep(stepOf() + 1);
    else if (ev.key === "ArrowLeft" && ev.target !== slider) setStep(stepOf() - 1);
    else if (ev.key === "Home") setStep(0);
    else if (ev.key === "End") setStep(T);
  });

  // static text: the header and the list of violation steps (all built with textContent)
  slider.max = String(T);
  $("viewbox").hidden = DIM !== 3;
  $("title").textContent = `${D.scenario} · ${D.planner}`;
  $("summary").textContent = [`seed ${D.seed === null ? "—" : D.seed}`,
    `${D.outcome}${D.collision ? ` (${D.collision})` : ""} after ${T} steps`,
    ...(DIM === 3 ? ["3D", `${N} UAVs`, `${M} sphere${M === 1 ? "" : "s"}`,
      `${C} building${C === 1 ? "" : "s"}`] : [`${N} UAVs`, `${M} obstacle${M === 1 ? "" : "s"}`]),
    `τ = ${D.tau} s`,
    `${D.violations.length} step${D.violations.length === 1 ? "" : "s"} with a safety violation`,
  ].join(" · ");
  const vbox = $("violations");
  const head = document.createElement("div");
  head.textContent = D.violations.length
    ? `Safety violations (separation < ${D.d_uav} m or clearance < ${D.d_obs} m) on steps:`
    : `No safety violation (separation ≥ ${D.d_uav} m, clearance ≥ ${D.d_obs} m).`;
  vbox.append(head);
  for (const k of D.violations.slice(0, 200)) {
    const btn = document.createElement("button");
    btn.textContent = String(k);
    btn.title = `jump to step ${k}`;
    btn.addEventListener("click", () => setStep(k));
    vbox.append(btn);
  }
  if (D.violations.length > 200) vbox.append(` … and ${D.violations.length - 200} more`);

  // read-only hook for tests and benchmarks
  window.eosppReplay = Object.freeze({
    steps: T,
    uavs: N,
    dimension: DIM,
    get step() { return stepOf(); },
    get axes() { return [U, V]; },   // the world axes across and up the map (0 x, 1 y, 2 z)
    setView(name) { projection.value = name; setAxes(name); layout(); },   // 3D: xy, xz, yz
    get playing() { return playing; },
    setStep,
    // the rows of the target points drawn at the shown step (the leg being flown), and each
    // UAV's light there ([r, g, b], null without lights)
    drawnTargets() { return rowAt(D.assignment, Math.min(Math.floor(t), T)).filter((j) => j >= 0); },
    lights() { return LIGHTS ? Array.from({ length: N }, (_, i) => lightOf(i, t)) : null; },
    play() { setPlaying(true); },
    pause() { setPlaying(false); },
    // the UAV centres of the last frame on the view's axes, mapped back from the pixels
    // they were drawn at, m: (N, 2)
    drawnPositions() {
      const out = [];
      for (let i = 0; i < N; i++) {
        out.push([U0 + (drawnPx[2 * i] - view.ox) / view.s,
          V1 - (drawnPx[2 * i + 1] - view.oy) / view.s]);
      }
      return out;
    },
    // the palette colour each UAV of the last frame was filled with (-1: grey, or 2D)
    drawnColours() { return Array.from(drawnColour); },
    // the same centres in CSS pixels of the map canvas, as passed to arc()
    drawnPixels() {
      const out = [];
      for (let i = 0; i < N; i++) out.push([drawnPx[2 * i], drawnPx[2 * i + 1]]);
      return out;
    },
    fps,
    drawMs() { return drawTimes.length ? drawTimes.reduce((a, b) => a + b, 0) / drawTimes.length : 0; },
    describe,
  });
  layout();
})();
