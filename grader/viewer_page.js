// The replay viewer's page script (grader/viewer.py inlines it): decodes the embedded replay and
// draws scan k. It fetches nothing: the data is in the page, so it works from file:// offline.
"use strict";

(async function viewer() {
  const root = document.getElementById("viewer");
  const status = document.getElementById("status");
  if (typeof DecompressionStream === "undefined") {
    status.textContent = "This browser cannot decompress the replay (DecompressionStream): " +
      "open the page in a current Chrome, Firefox or Safari.";
    return;
  }
  const b64 = document.getElementById("viewer-data").textContent.trim();
  const packed = Uint8Array.from(atob(b64), (c) => c.charCodeAt(0));
  const stream = new Blob([packed]).stream().pipeThrough(new DecompressionStream("gzip"));
  const buffer = await new Response(stream).arrayBuffer();
  const headerLength = new DataView(buffer).getUint32(0, true);
  const header = JSON.parse(new TextDecoder().decode(new Uint8Array(buffer, 4, headerLength)));
  const start = 4 + headerLength;
  const kinds = {
    uint8: Uint8Array, int8: Int8Array, int32: Int32Array, uint32: Uint32Array,
    int64: BigInt64Array, float32: Float32Array, float64: Float64Array,
  };
  const A = {};
  for (const [name, [dtype, offset, count]] of Object.entries(header.arrays)) {
    A[name] = new kinds[dtype](buffer, start + offset, count);
  }
  const meta = header.meta;
  const g = meta.geometry;
  const W = g.width, H = g.height, size = W * H;
  const resX = g.resolution, resY = g.resolution_y ?? g.resolution;
  const kept = A.kept;
  const P = meta.palette;
  const berkeley = meta.lab === "berkeley";
  const EXACT = 1e-9;

  // -- the page's parts ---------------------------------------------------------------------
  const el = (tag, attrs = {}, text = "") => {
    const node = document.createElement(tag);
    for (const [k, v] of Object.entries(attrs)) node.setAttribute(k, v);
    if (text) node.textContent = text;
    return node;
  };
  status.textContent = "";
  if (meta.scans === 0) {
    root.dataset.scan = "none";
    root.dataset.firstDivergence = "none";
    root.dataset.ready = "true";
    root.append(el("p", { id: "empty", class: "note" },
      "This run has no scans: the bag gave the solution nothing to map, so there is nothing " +
      "to replay."));
    return;
  }
  const controls = el("div", { class: "controls" });
  const play = el("button", { id: "play", type: "button" }, "Play");
  const back = el("button", { id: "previous", type: "button", title: "previous scan (←)" }, "◀");
  const next = el("button", { id: "next", type: "button", title: "next scan (→)" }, "▶");
  const slider = el("input", {
    id: "scan-slider", type: "range", min: "0", max: String(kept.length - 1), value: "0",
    "aria-label": "scan",
  });
  const jumps = [];
  const jump = (id, label, scan) => {
    const button = el("button", { id, type: "button" }, label);
    if (scan === null || scan === undefined) {
      button.disabled = true;
      button.title = "none in this run";
    } else {
      button.textContent = `${label} (scan ${scan})`;
      button.addEventListener("click", () => showScan(scan));
    }
    jumps.push(button);
  };
  jump("first-divergence", "First divergence", meta.first_divergence);
  if (!berkeley) jump("first-wrong-update", "First wrong update", meta.first_wrong_update);
  if (meta.crash_scan !== null) jump("crash", "Crash", meta.crash_scan);
  controls.append(back, play, next, slider, ...jumps);
  const info = el("div", { id: "info", class: "info" });
  const pointer = el("div", { id: "pointer", class: "info" }, "Point at a cell for its values.");
  const maps = el("div", { class: "maps" });
  const panels = {};
  const panel = (key, caption) => {
    const figure = el("figure", { class: "panel", id: `panel-${key}` });
    const stack = el("div", { class: "stack" });
    const cells = el("canvas", { id: `map-${key}`, width: String(W), height: String(H) });
    const scale = Math.max(1, Math.ceil(420 / Math.max(W, H)));
    const overlay = el("canvas", {
      id: `overlay-${key}`, class: "overlay", width: String(W * scale), height: String(H * scale),
    });
    stack.style.aspectRatio = `${W} / ${H}`;
    stack.append(cells, overlay);
    figure.append(stack, el("figcaption", {}, caption));
    maps.append(figure);
    overlay.addEventListener("mousemove", (event) => pointAt(event, overlay));
    panels[key] = { cells, overlay, scale, image: cells.getContext("2d").createImageData(W, H) };
  };
  panel("mine", "yours");
  if (meta.has_reference) {
    panel("right", "reference");
    panel("diff", "difference");
  }
  const legend = el("p", { class: "legend" });
  const swatch = (rgb, text) => {
    const s = el("span", { class: "swatch" });
    s.style.background = `rgb(${rgb.join(",")})`;
    legend.append(s, ` ${text}  `);
  };
  if (meta.has_reference) {
    if (berkeley) {
      swatch(P.near, "differs by at most one update step");
      swatch(P.extra, "more occupied than the reference");
      swatch(P.missing, "more free than the reference");
    } else {
      swatch(P.missing, "occupied in the reference, not in yours");
      swatch(P.extra, "occupied in yours, not in the reference");
      swatch(P.other, "other difference (free, unknown, c-space)");
    }
  }
  if (berkeley) {
    legend.append(el("br"), "Outlined in amber: the voxels the scan changed, on each map.");
  }
  const frames = meta.frames;
  const frameText = (berkeley ? [
    frames.map && `fixed frame (the map's): ${frames.map}`,
    frames.base && `the node's pose: ${frames.map} → ${frames.base}`,
    frames.laser && `laser: ${frames.laser}`,
  ] : [
    frames.map && `map frame: ${frames.map}`,
    frames.odom && `odometry: ${frames.odom} → ${frames.base}`,
    frames.laser && `laser: ${frames.laser}`,
  ]).filter(Boolean).join(" · ");
  root.append(controls, info, maps, legend, pointer, el("p", { id: "frames" }, frameText));
  if (meta.crash_scan !== null) {
    root.append(el("pre", { id: "crash-message", class: "crash" },
      `The run crashed in scan ${meta.crash_scan}:\n${meta.crash_message}`));
  }

  // -- the maps, scan by scan: keyframes every K kept scans, then the changes since -----------
  const K = 16;
  const Values = berkeley ? Float64Array : Int8Array;
  function timeline(side) {
    if (!A[`${side}_offsets`]) return null;
    const offsets = A[`${side}_offsets`], cells = A[`${side}_cells`], values = A[`${side}_values`];
    const count = offsets.length - 1;
    const state = new Values(size).fill(meta.initial);
    const keyframes = [];
    for (let j = 0; j < count; j++) {
      for (let c = offsets[j]; c < offsets[j + 1]; c++) state[cells[c]] = values[c];
      if (j % K === 0) keyframes.push(state.slice());
    }
    return { offsets, cells, values, count, keyframes };
  }
  const sides = { mine: timeline("mine"), right: timeline("right") };
  function stateAt(side, i) {
    const t = sides[side];
    const last = Math.min(i, t.count - 1);
    if (last < 0) return new Values(size).fill(meta.initial);
    const j0 = last - (last % K);
    const state = t.keyframes[j0 / K].slice();
    for (let j = j0 + 1; j <= last; j++) {
      for (let c = t.offsets[j]; c < t.offsets[j + 1]; c++) state[t.cells[c]] = t.values[c];
    }
    return state;
  }
  const index = (x, y) => (g.layout === "x_major" ? x * H + y : y * W + x);

  // the report's colours: render.kth_rgb / kth_diff_rgb, render.berkeley_map_rgb / berkeley_diff_rgb
  const kthLut = new Uint8Array(256 * 3);
  for (let v = -128; v < 128; v++) {
    const rgb = P.kth[String(v)] ?? P.kth_other;
    kthLut.set(rgb, (v + 128) * 3);
  }
  // a NaN voxel is drawn unknown, as the report draws it (render's nan_to_num)
  // numpy's round: half to even (log-odds -0.847 is 178.5 exactly, which numpy makes 178)
  const roundEven = (v) => {
    const f = Math.floor(v), d = v - f;
    return d > 0.5 || (d === 0.5 && f % 2 !== 0) ? f + 1 : f;
  };
  const gray = (l) => (Number.isNaN(l) ? 128 : roundEven(255 * (1 - 1 / (1 + Math.exp(-l)))));
  function colour(value, out, at) {
    if (berkeley) {
      const v = gray(value);
      out[at] = v; out[at + 1] = v; out[at + 2] = v;
    } else {
      const o = (value + 128) * 3;
      out[at] = kthLut[o]; out[at + 1] = kthLut[o + 1]; out[at + 2] = kthLut[o + 2];
    }
    out[at + 3] = 255;
  }
  function paint(key, state) {
    const { image, cells } = panels[key];
    const px = image.data;
    for (let r = 0; r < H; r++) {
      const y = H - 1 - r;
      for (let x = 0; x < W; x++) colour(state[index(x, y)], px, (r * W + x) * 4);
    }
    cells.getContext("2d").putImageData(image, 0, 0);
  }
  const OCCUPIED = -2;
  function paintDiff(mine, right) {
    const { image, cells } = panels.diff;
    const px = image.data;
    const set = (at, rgb) => { px[at] = rgb[0]; px[at + 1] = rgb[1]; px[at + 2] = rgb[2]; };
    for (let r = 0; r < H; r++) {
      const y = H - 1 - r;
      for (let x = 0; x < W; x++) {
        const i = index(x, y), at = (r * W + x) * 4;
        const a = mine[i], b = right[i];
        colour(b, px, at);
        if (berkeley) {
          const gap = (Number.isNaN(a) ? 0 : a) - b;
          if (gap > meta.step + EXACT) set(at, P.extra);
          else if (gap < -meta.step - EXACT) set(at, P.missing);
          else if (Math.abs(gap) > EXACT) set(at, P.near);
        } else {
          for (let c = 0; c < 3; c++) px[at + c] = Math.floor((px[at + c] + 470) / 3);
          if (a === OCCUPIED && b !== OCCUPIED) set(at, P.extra);
          else if (b === OCCUPIED && a !== OCCUPIED) set(at, P.missing);
          else if (a !== b) set(at, P.other);
        }
      }
    }
    cells.getContext("2d").putImageData(image, 0, 0);
  }

  // -- what the scan saw: rays, end points, the pose and the path ------------------------------
  const toPixel = (scale, wx, wy) => [
    ((wx - g.origin_x) / resX) * scale,
    (H - (wy - g.origin_y) / resY) * scale,
  ];
  function drawOverlay(key, i, scan) {
    const { overlay, scale } = panels[key];
    const ctx = overlay.getContext("2d");
    ctx.clearRect(0, 0, overlay.width, overlay.height);
    const pose = (k) => [A.poses[3 * k], A.poses[3 * k + 1], A.poses[3 * k + 2]];
    ctx.strokeStyle = "rgba(230, 40, 40, 0.8)";
    ctx.lineWidth = 1.5;
    ctx.beginPath();
    let drawing = false;  // a scan without a pose (no TF yet) breaks the path
    for (let k = 0; k <= scan; k++) {
      const [px, py] = toPixel(scale, ...pose(k));
      if (!Number.isFinite(px) || !Number.isFinite(py)) { drawing = false; continue; }
      if (drawing) ctx.lineTo(px, py); else ctx.moveTo(px, py);
      drawing = true;
    }
    ctx.stroke();
    const [x, y, yaw] = pose(scan);
    if (!Number.isFinite(x) || !Number.isFinite(y) || !Number.isFinite(yaw)) return;
    const [rangeMin, rangeMax] = [A.limits[2 * i], A.limits[2 * i + 1]];
    const [angleMin, increment] = [A.angles[2 * i], A.angles[2 * i + 1]];
    const [ox, oy] = toPixel(scale, x, y);
    ctx.strokeStyle = "rgba(0, 200, 255, 0.35)";
    ctx.fillStyle = "rgb(0, 120, 255)";
    ctx.lineWidth = 1;
    for (let b = A.range_offsets[i]; b < A.range_offsets[i + 1]; b++) {
      const r = A.ranges[b];
      if (!(r > rangeMin && r < rangeMax)) continue;
      const angle = angleMin + (b - A.range_offsets[i]) * increment + yaw;
      const [ex, ey] = toPixel(scale, x + r * Math.cos(angle), y + r * Math.sin(angle));
      ctx.beginPath(); ctx.moveTo(ox, oy); ctx.lineTo(ex, ey); ctx.stroke();
      ctx.fillRect(ex - 1.5, ey - 1.5, 3, 3);
    }
    ctx.fillStyle = "rgb(230, 40, 40)";
    ctx.beginPath(); ctx.arc(ox, oy, 4, 0, 2 * Math.PI); ctx.fill();
    ctx.strokeStyle = "rgb(230, 40, 40)";
    ctx.lineWidth = 2;
    ctx.beginPath(); ctx.moveTo(ox, oy);
    ctx.lineTo(ox + 12 * Math.cos(yaw), oy - 12 * Math.sin(yaw)); ctx.stroke();
    if (key === "mine" && A.update_rects && i < A.update_ok.length) {
      const [rx, ry, rw, rh] = A.update_rects.subarray(4 * i, 4 * i + 4);
      ctx.strokeStyle = A.update_ok[i] ? "rgb(26, 160, 60)" : "rgb(200, 20, 20)";
      ctx.lineWidth = 2;
      ctx.strokeRect(rx * scale, (H - ry - rh) * scale, rw * scale, rh * scale);
    }
    const touched = sides[key];  // Berkeley: the voxels this scan changed, on each map
    if (berkeley && touched && i < touched.count) {
      const t = touched;
      // outlined, so that the voxel's own colour stays readable under it
      ctx.strokeStyle = "rgba(255, 190, 0, 0.9)";
      ctx.lineWidth = 1;
      for (let c = t.offsets[i]; c < t.offsets[i + 1]; c++) {
        const cell = t.cells[c];
        const cx = g.layout === "x_major" ? Math.floor(cell / H) : cell % W;
        const cy = g.layout === "x_major" ? cell % H : Math.floor(cell / W);
        ctx.strokeRect(cx * scale + 0.5, (H - 1 - cy) * scale + 0.5, scale - 1, scale - 1);
      }
    }
  }

  // -- showing scan k -----------------------------------------------------------------------
  let position = 0;
  let shown = { mine: null, right: null };
  const stampText = (ns) => {
    const s = ns / 1000000000n, rest = ns % 1000000000n;
    return `${s}.${String(rest < 0n ? -rest : rest).padStart(9, "0")} s`;
  };
  function show(i) {
    position = Math.max(0, Math.min(kept.length - 1, i));
    const scan = kept[position];
    shown = { mine: stateAt("mine", position), right: sides.right && stateAt("right", position) };
    paint("mine", shown.mine);
    drawOverlay("mine", position, scan);
    if (sides.right) {
      paint("right", shown.right);
      paintDiff(shown.mine, shown.right);
      drawOverlay("right", position, scan);
      drawOverlay("diff", position, scan);
    }
    slider.value = String(position);
    const [x, y, yaw] = [A.poses[3 * scan], A.poses[3 * scan + 1], A.poses[3 * scan + 2]];
    const lines = [
      `scan ${scan} of ${meta.scans} (index from 0) · stamp ${stampText(A.stamps[scan])}`,
      `laser pose x ${x.toFixed(3)} m, y ${y.toFixed(3)} m, yaw ${yaw.toFixed(3)} rad`,
    ];
    if (A.update_rects && position < A.update_ok.length) {
      const [rx, ry, rw, rh] = A.update_rects.subarray(4 * position, 4 * position + 4);
      const verdict = A.update_ok[position] ? "right" : "wrong";
      lines.push(`update x=${rx}, y=${ry}, width=${rw}, height=${rh}: ${verdict}`);
    }
    if (meta.crash_scan !== null && scan >= meta.crash_scan) {
      lines.push(berkeley
        ? `your node crashed in this scan's callback: your map is as that callback left it`
        : `your run crashed in this scan: the map is the one after scan ${scan - 1}`);
    }
    if (meta.first_divergence !== null && scan >= meta.first_divergence) {
      lines.push(`the maps have differed since scan ${meta.first_divergence}`);
    }
    info.replaceChildren(...lines.map((line) => el("div", {}, line)));
    root.dataset.scan = String(scan);
    if (location.hash !== `#scan=${scan}`) history.replaceState(null, "", `#scan=${scan}`);
  }
  function showScan(scan) {
    let i = 0;
    while (i + 1 < kept.length && kept[i + 1] <= scan) i++;
    show(i);
  }
  function pointAt(event, overlay) {
    const box = overlay.getBoundingClientRect();
    const x = Math.floor(((event.clientX - box.left) / box.width) * W);
    const y = H - 1 - Math.floor(((event.clientY - box.top) / box.height) * H);
    if (x < 0 || y < 0 || x >= W || y >= H) return;
    const i = index(x, y);
    const fmt = (v) => (berkeley ? `log-odds ${v.toFixed(4)}` : `value ${v}`);
    root.dataset.pointerMine = String(shown.mine[i]);
    if (shown.right) root.dataset.pointerRight = String(shown.right[i]);
    const parts = [`cell (${x}, ${y})`, `yours ${fmt(shown.mine[i])}`];
    if (shown.right) parts.push(`reference ${fmt(shown.right[i])}`);
    pointer.textContent = parts.join(" · ");
    root.dataset.pointer = `${x},${y}`;
  }

  let timer = null;
  play.addEventListener("click", () => {
    if (timer) {
      clearInterval(timer);
      timer = null;
      play.textContent = "Play";
      return;
    }
    play.textContent = "Pause";
    timer = setInterval(() => {
      if (position >= kept.length - 1) play.click(); else show(position + 1);
    }, 100);
  });
  back.addEventListener("click", () => show(position - 1));
  next.addEventListener("click", () => show(position + 1));
  slider.addEventListener("input", () => show(Number(slider.value)));
  document.addEventListener("keydown", (event) => {
    if (event.key === "ArrowLeft") { show(position - 1); event.preventDefault(); }
    if (event.key === "ArrowRight") { show(position + 1); event.preventDefault(); }
  });
  const fromHash = () => {
    const match = /scan=(\d+)/.exec(location.hash);
    return match ? Number(match[1]) : null;
  };
  window.addEventListener("hashchange", () => {
    const scan = fromHash();
    if (scan !== null && scan !== kept[position]) showScan(scan);
  });
  root.dataset.firstDivergence = meta.first_divergence === null ? "none"
    : String(meta.first_divergence);
  const wanted = fromHash();
  showScan(wanted === null ? 0 : wanted);
  root.dataset.ready = "true";
})().catch((error) => {
  document.getElementById("status").textContent = `The viewer failed: ${error}`;
  document.getElementById("viewer").dataset.ready = "error";
});
