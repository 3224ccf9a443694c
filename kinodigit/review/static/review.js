// kinodigit review page. Plain JavaScript, no build step. The server does the work; this page draws,
// takes clicks and keys, and sends each edit to the server, in order, which saves it before it answers.
//
// Image coordinates: (x, y) px with the origin at the centre of the top-left pixel, as everywhere in
// kinodigit. The frame is drawn with pixel (row i, col j) covering [j - 0.5, j + 0.5] x [i - 0.5, i + 0.5]
// in image coordinates, and the view maps image to canvas pixels by  canvas = image * scale + offset.
"use strict";

const params = new URLSearchParams(location.search);
const TOKEN = params.get("token") || "";
const COLOURS = {
  seeded: "#36c5f0", corrected: "#b388ff", tracked: "#3ddc84", predicted: "#ffab40",
  interpolated: "#cddc39", lost: "#ff5252", missing: "#888888", estimated: "#ff80ab",
};
const LOUPE_ZOOM = 8;
const UNCERTAIN_PX = 0.5;  // a tracked sample with a larger sigma_px is drawn dashed (and listed as flagged)

// the ring's dash: long dashes for an estimate (a person's estimate of a hidden landmark), short for an
// uncertain tracked sample, solid otherwise
function ringDash(p) {
  if (p.status === "estimated") return [5, 3];
  return p.sigma != null && p.sigma > UNCERTAIN_PX ? [3, 3] : [];
}

const kd = {  // the page's state; exposed as window.kd for tests
  info: null, camera: 0, frame: 0, landmark: 0, scale: 1, ox: 0, oy: 0,
  tracks: {}, clicks: new Map(), flagged: [], flagIndex: -1, curves: [], images: new Map(),
  cursor: null, queue: Promise.resolve(), pending: 0, lastEdit: null, job: null, labels: true,
  saved: new Map(),  // the clicks as the server last said: what an edit says it saw
  mine: [],  // this tab's edits, oldest first (undo undoes this tab's own, or the last one it loaded)
};
window.kd = kd;

const $ = (id) => document.getElementById(id);
const canvas = $("canvas"), ctx = canvas.getContext("2d");
const loupe = $("loupe"), lctx = loupe.getContext("2d");

function url(path) { return path + (path.includes("?") ? "&" : "?") + "token=" + encodeURIComponent(TOKEN); }

async function api(path, body) {
  const opts = body === undefined ? {} : {
    method: "POST", headers: { "Content-Type": "application/json" }, body: JSON.stringify(body),
  };
  opts.headers = Object.assign({ "X-Kinodigit-Token": TOKEN }, opts.headers || {});
  const r = await fetch(path, opts);
  const data = await r.json().catch(() => ({}));
  if (!r.ok) {
    const err = new Error(data.error || `${r.status} ${r.statusText}`);
    err.status = r.status;
    throw err;
  }
  return data;
}

function status(text, error = false) {
  const el = $("status");
  el.textContent = text;
  el.classList.toggle("error", error);
}

// -- the edit queue: edits are sent one at a time, in the order they were made --------------------
function enqueue(what, fn) {
  kd.pending += 1;
  kd.queue = kd.queue.then(fn).then(
    (msg) => { kd.pending -= 1; if (msg) status(msg); },
    (err) => { kd.pending -= 1; status(`${what} failed: ${err.message}`, true); });
  return kd.queue;
}

const key = (c, f, k) => `${c}/${f}/${k}`;

function applyEdit(edit) {  // the server's answer: shown, and the value the next edit there says it saw
  const k = key(edit.camera, edit.frame, edit.landmark);
  for (const m of [kd.clicks, kd.saved]) { if (edit.after) m.set(k, edit.after); else m.delete(k); }
}

// the click the server holds at (c, f, k), as this page last heard: sent with an edit (versioned writes)
function seenAt(c, f, k) {
  const v = kd.saved.get(key(c, f, k));
  return v ? { x_px: v.x_px, y_px: v.y_px, status: v.status } : null;
}

// an edit refused because another tab changed the click (409): show it, load what is saved, redraw
async function refused(err) {
  if (err.status !== 409) throw err;
  await loadClicks();
  draw();
  throw new Error(`${err.message} (reloaded)`);
}

// -- loading ---------------------------------------------------------------------------------------
async function loadClicks() {
  const data = await api("/api/clicks");
  kd.clicks = new Map(data.clicks.map((c) => [key(c.camera, c.frame, c.landmark), c]));
  kd.saved = new Map(kd.clicks);
  kd.mine = [];
  kd.loadedEdit = data.last_edit;  // undo may go back through what was there when the page loaded
}

async function loadTracks(c) { kd.tracks[c] = await api(`/api/tracks/${c}`); }

async function loadFlagged() {
  kd.flagged = (await api("/api/flagged")).flagged;
  $("n-flagged").textContent = `(${kd.flagged.length})`;
  const ol = $("flagged");
  ol.replaceChildren(...kd.flagged.map((f, i) => {
    const li = document.createElement("li");
    const cam = f.camera === null ? "3-D" : kd.info.cameras[f.camera].name;
    li.textContent = `${f.frame}${f.frames > 1 ? "-" + (f.frame + f.frames - 1) : ""} ${cam} `
      + `${kd.info.landmarks[f.landmark]}: ${f.why}`;
    li.dataset.index = i;
    li.onclick = () => gotoFlag(i);
    return li;
  }));
}

function image(c, f) {
  const k = `${c}/${f}`;
  let img = kd.images.get(k);
  if (!img) {
    img = new Image();
    img.onload = () => { if (c === kd.camera && f === kd.frame) draw(); };
    img.src = url(`/api/frame/${c}/${f}`);
    kd.images.set(k, img);
    if (kd.images.size > 60) kd.images.delete(kd.images.keys().next().value);
  }
  return img;
}

async function loadCurves() {
  kd.curves = [];
  if (!kd.info.calibrated) return;
  const want = [kd.camera, kd.frame, kd.landmark];
  const data = await api(`/api/epipolar/${kd.camera}/${kd.frame}/${kd.landmark}`);
  if (want[0] === kd.camera && want[1] === kd.frame && want[2] === kd.landmark) { kd.curves = data.curves; draw(); }
}

// -- geometry: image <-> canvas <-> page -------------------------------------------------------------
function toImage(cx, cy) { return [(cx - kd.ox) / kd.scale, (cy - kd.oy) / kd.scale]; }
function toCanvas(x, y) { return [x * kd.scale + kd.ox, y * kd.scale + kd.oy]; }
kd.imageToClient = (x, y) => {  // for tests: where on the page image point (x, y) is
  const r = canvas.getBoundingClientRect(), [cx, cy] = toCanvas(x, y);
  return [r.left + cx, r.top + cy];
};

function fit() {
  const cam = kd.info.cameras[kd.camera];
  const w = canvas.width, h = canvas.height;
  kd.scale = Math.min(w / cam.width, h / cam.height);
  kd.ox = (w - cam.width * kd.scale) / 2 + 0.5 * kd.scale;
  kd.oy = (h - cam.height * kd.scale) / 2 + 0.5 * kd.scale;
  draw();
}

function zoomAt(cx, cy, factor) {  // keep the image point under (cx, cy) where it is
  const [x, y] = toImage(cx, cy);
  kd.scale = Math.min(Math.max(kd.scale * factor, 0.05), 64);
  kd.ox = cx - x * kd.scale;
  kd.oy = cy - y * kd.scale;
  draw();
}
kd.setZoom = (scale, x, y) => {  // for tests and keys: scale, centred on image point (x, y)
  kd.scale = scale;
  kd.ox = canvas.width / 2 - x * scale;
  kd.oy = canvas.height / 2 - y * scale;
  draw();
};

function resize() {
  const view = $("view");
  canvas.width = view.clientWidth;
  canvas.height = view.clientHeight;
}

// -- what is shown at a frame ----------------------------------------------------------------------
function pointOf(c, f, k) {
  const click = kd.clicks.get(key(c, f, k));
  if (click) return { x: click.x_px, y: click.y_px, status: click.status, clicked: true };
  const t = kd.tracks[c];
  if (!t) return null;
  const xy = t.xy_px[f][k];
  if (!xy) return { x: NaN, y: NaN, status: t.status[f][k], clicked: false };
  return { x: xy[0], y: xy[1], status: t.status[f][k], sigma: t.sigma_px[f][k], clicked: false };
}
kd.pointOf = pointOf;

function draw() {
  if (!kd.info) return;
  ctx.setTransform(1, 0, 0, 1, 0, 0);
  ctx.fillStyle = "#111";
  ctx.fillRect(0, 0, canvas.width, canvas.height);
  const img = image(kd.camera, kd.frame);
  if (img.complete && img.naturalWidth) {
    ctx.imageSmoothingEnabled = kd.scale < 2;
    ctx.setTransform(kd.scale, 0, 0, kd.scale, kd.ox - 0.5 * kd.scale, kd.oy - 0.5 * kd.scale);
    ctx.drawImage(img, 0, 0);
    ctx.setTransform(1, 0, 0, 1, 0, 0);
  }
  ctx.lineWidth = 1.5;
  ctx.setLineDash([6, 4]);
  for (const curve of kd.curves) {
    ctx.strokeStyle = "#ff4df0";
    ctx.beginPath();
    curve.points.forEach(([x, y], i) => { const [cx, cy] = toCanvas(x, y); if (i) ctx.lineTo(cx, cy); else ctx.moveTo(cx, cy); });
    ctx.stroke();
  }
  ctx.setLineDash([]);
  ctx.font = "12px system-ui, sans-serif";
  kd.info.landmarks.forEach((name, k) => {
    const p = pointOf(kd.camera, kd.frame, k);
    if (!p || !Number.isFinite(p.x)) return;
    const [cx, cy] = toCanvas(p.x, p.y);
    const colour = COLOURS[p.status] || "#fff";
    const selected = k === kd.landmark;
    ctx.strokeStyle = colour;
    ctx.lineWidth = selected ? 2.5 : 1.5;
    ctx.setLineDash(ringDash(p));
    ctx.beginPath();
    ctx.arc(cx, cy, selected ? 9 : 6, 0, 2 * Math.PI);
    ctx.stroke();
    ctx.setLineDash([]);
    ctx.beginPath();  // a cross at the exact point: upright, or diagonal for an estimate
    if (p.status === "estimated") {
      ctx.moveTo(cx - 2, cy - 2); ctx.lineTo(cx + 2, cy + 2); ctx.moveTo(cx - 2, cy + 2); ctx.lineTo(cx + 2, cy - 2);
    } else {
      ctx.moveTo(cx - 3, cy); ctx.lineTo(cx + 3, cy); ctx.moveTo(cx, cy - 3); ctx.lineTo(cx, cy + 3);
    }
    ctx.stroke();
    if (!kd.labels && !selected) return;
    ctx.fillStyle = "rgba(0,0,0,0.65)";
    const label = name + (p.clicked ? " *" : "");
    const w = ctx.measureText(label).width;
    ctx.fillRect(cx + 9, cy - 16, w + 6, 15);
    ctx.fillStyle = selected ? "#ffff66" : colour;
    ctx.fillText(label, cx + 12, cy - 5);
  });
  $("zoom").textContent = kd.scale >= 1 ? kd.scale.toFixed(kd.scale < 10 ? 2 : 1) : kd.scale.toFixed(3);
  drawLoupe();
  renderLandmarks();
}

function drawLoupe() {
  lctx.setTransform(1, 0, 0, 1, 0, 0);
  lctx.fillStyle = "#000";
  lctx.fillRect(0, 0, loupe.width, loupe.height);
  if (!kd.cursor) return;
  const img = image(kd.camera, kd.frame);
  const [x, y] = kd.cursor, z = LOUPE_ZOOM, c = loupe.width / 2;
  if (img.complete && img.naturalWidth) {
    lctx.imageSmoothingEnabled = false;
    // loupe pixel = (image - cursor) * z + c, with image pixel j covering [j - 0.5, j + 0.5]
    lctx.setTransform(z, 0, 0, z, c - (x + 0.5) * z, c - (y + 0.5) * z);
    lctx.drawImage(img, 0, 0);
    lctx.setTransform(1, 0, 0, 1, 0, 0);
  }
  kd.info.landmarks.forEach((name, k) => {
    const p = pointOf(kd.camera, kd.frame, k);
    if (!p || !Number.isFinite(p.x)) return;
    const lx = (p.x - x) * z + c, ly = (p.y - y) * z + c;
    lctx.strokeStyle = COLOURS[p.status] || "#fff";
    lctx.lineWidth = 1.5;
    lctx.setLineDash(ringDash(p));
    lctx.beginPath();
    lctx.arc(lx, ly, 5, 0, 2 * Math.PI);
    lctx.stroke();
    lctx.setLineDash([]);
  });
  lctx.strokeStyle = "#ffff66";
  lctx.lineWidth = 1;
  lctx.beginPath();
  lctx.moveTo(c, c - 12); lctx.lineTo(c, c - 3); lctx.moveTo(c, c + 3); lctx.lineTo(c, c + 12);
  lctx.moveTo(c - 12, c); lctx.lineTo(c - 3, c); lctx.moveTo(c + 3, c); lctx.lineTo(c + 12, c);
  lctx.stroke();
}

function renderLandmarks() {
  const ol = $("landmarks");
  if (ol.children.length !== kd.info.landmarks.length) {
    ol.replaceChildren(...kd.info.landmarks.map((name, k) => {
      const li = document.createElement("li");
      li.onclick = () => selectLandmark(k);
      return li;
    }));
  }
  kd.info.landmarks.forEach((name, k) => {
    const li = ol.children[k];
    const p = pointOf(kd.camera, kd.frame, k);
    const st = p ? p.status : "missing";
    const sig = p && p.sigma != null ? ` ${p.sigma.toFixed(2)} px` : "";
    li.innerHTML = `<span class="dot" style="background:${COLOURS[st] || "#fff"}"></span>${name}`
      + ` <small>${st}${p && p.clicked ? " (click)" : ""}${sig}</small>`;
    li.classList.toggle("selected", k === kd.landmark);
  });
}

// -- navigation ------------------------------------------------------------------------------------
function setFrame(f) {
  kd.frame = Math.min(Math.max(f, 0), kd.info.n_frames - 1);
  $("slider").value = kd.frame;
  $("frame").value = kd.frame;
  image(kd.camera, Math.min(kd.frame + 1, kd.info.n_frames - 1));  // prefetch the next frame
  draw();
  loadCurves().catch((e) => status(`epipolar lines: ${e.message}`, true));
}

async function setCamera(c) {
  kd.camera = c;
  $("camera").value = c;
  if (!kd.tracks[c]) await loadTracks(c);
  fit();
  setFrame(kd.frame);
}

function selectLandmark(k) {
  kd.landmark = (k + kd.info.landmarks.length) % kd.info.landmarks.length;
  draw();
  loadCurves().catch((e) => status(`epipolar lines: ${e.message}`, true));
}

async function gotoFlag(i) {
  if (!kd.flagged.length) { status("nothing flagged"); return; }
  kd.flagIndex = (i + kd.flagged.length) % kd.flagged.length;
  const f = kd.flagged[kd.flagIndex];
  if (f.camera !== null && f.camera !== kd.camera) await setCamera(f.camera);
  kd.landmark = f.landmark;
  setFrame(f.frame);
  [...$("flagged").children].forEach((li, n) => li.classList.toggle("selected", n === kd.flagIndex));
  $("flagged").children[kd.flagIndex].scrollIntoView({ block: "nearest" });
  status(`flagged ${kd.flagIndex + 1} of ${kd.flagged.length}: frame ${f.frame}, `
    + `${kd.info.landmarks[f.landmark]}, ${f.why}${f.frames > 1 ? ` (${f.frames} frames)` : ""}`);
}

// -- edits -----------------------------------------------------------------------------------------
function clickAt(x, y) {
  const c = kd.camera, f = kd.frame, k = kd.landmark;
  const cam = kd.info.cameras[c];
  if (!(x >= -0.5 && x <= cam.width - 0.5 && y >= -0.5 && y <= cam.height - 0.5)) {
    status("outside the image: not saved", true);
    return Promise.resolve();
  }
  const prev = kd.clicks.get(key(c, f, k));
  kd.clicks.set(key(c, f, k), { x_px: x, y_px: y, status: prev ? prev.status : "saving" });  // drawn at once
  draw();
  return enqueue("click", async () => {
    const r = await api("/api/click", { camera: c, frame: f, landmark: k, x_px: x, y_px: y,
      before: seenAt(c, f, k) }).catch(refused);
    applyEdit(r.edit);
    kd.lastEdit = r.edit;
    kd.mine.push(r.edit.n);
    draw();
    return `saved edit ${r.edit.n}: ${kd.info.landmarks[k]} at frame ${f} in ${cam.name} = `
      + `(${x.toFixed(2)}, ${y.toFixed(2)}) px, ${r.edit.after.status}`;
  });
}
kd.clickAt = clickAt;

function nudge(dx, dy) {
  const click = kd.clicks.get(key(kd.camera, kd.frame, kd.landmark));
  const p = click || pointOf(kd.camera, kd.frame, kd.landmark);
  if (!p || !Number.isFinite(p.x_px ?? p.x)) { status("no point to nudge at this frame", true); return; }
  clickAt((p.x_px ?? p.x) + dx, (p.y_px ?? p.y) + dy);
}

function deleteClick() {
  const c = kd.camera, f = kd.frame, k = kd.landmark;
  enqueue("delete", async () => {
    const r = await api("/api/delete", { camera: c, frame: f, landmark: k, before: seenAt(c, f, k) })
      .catch(refused);
    applyEdit(r.edit);
    kd.mine.push(r.edit.n);
    draw();
    return `deleted the click of ${kd.info.landmarks[k]} at frame ${f} (edit ${r.edit.n})`;
  });
}

// E: the click of the selected landmark at this frame becomes an estimate (the landmark is hidden here), or a
// key frame again; the server decides its status and saves it
function toggleEstimated() {
  const c = kd.camera, f = kd.frame, k = kd.landmark;
  enqueue("estimated", async () => {
    const seen = seenAt(c, f, k);  // after the edits queued before this one
    if (!seen) {
      status(`no click of ${kd.info.landmarks[k]} at frame ${f} to mark as estimated: click it first`, true);
      return "";
    }
    const r = await api("/api/estimated", { camera: c, frame: f, landmark: k,
      estimated: seen.status !== "estimated", before: seen }).catch(refused);
    applyEdit(r.edit);
    kd.mine.push(r.edit.n);
    draw();
    return `saved edit ${r.edit.n}: ${kd.info.landmarks[k]} at frame ${f} is ${r.edit.after.status}`;
  });
}

function undo() {
  enqueue("undo", async () => {
    const n = kd.mine.length ? kd.mine[kd.mine.length - 1] : kd.loadedEdit;
    if (n === null || n === undefined) return "nothing to undo";
    const r = await api("/api/undo", { n }).catch(refused);
    if (!r.edit) return "nothing to undo";
    if (kd.mine.length) kd.mine.pop(); else kd.loadedEdit = r.previous;
    const e = r.edit;
    applyEdit({ ...e, after: e.before });
    if (e.camera !== kd.camera) await setCamera(e.camera);
    kd.landmark = e.landmark;
    setFrame(e.frame);
    return `undid edit ${e.n} (${kd.info.landmarks[e.landmark]} at frame ${e.frame})`;
  });
}

function retrack() {
  const c = kd.camera, f = kd.frame, k = kd.landmark;
  enqueue("re-track", async () => {
    const { job } = await api("/api/retrack", { camera: c, landmark: k, frame: f });
    kd.job = { id: job, state: "running" };
    const bar = $("progress");
    bar.hidden = false;
    for (;;) {
      const s = await api(`/api/job/${job}`);
      kd.job = s;
      bar.max = s.total || 1;
      bar.value = s.done;
      status(`re-tracking ${kd.info.landmarks[k]} in ${kd.info.cameras[c].name} from frame ${f}: ${s.done}/${s.total}`);
      if (s.state !== "running") break;
      await new Promise((res) => setTimeout(res, 150));
    }
    bar.hidden = true;
    if (kd.job.state === "failed") throw new Error(kd.job.error);
    await loadTracks(c);
    await loadFlagged();
    draw();
    const ch = kd.job.changed;
    return `re-tracked ${kd.info.landmarks[k]} from frame ${f}: ${ch.length} frames changed`
      + (ch.length ? ` (${ch[0]}-${ch[ch.length - 1]})` : "");
  });
}

// -- input -----------------------------------------------------------------------------------------
let drag = null;
canvas.addEventListener("mousedown", (e) => { drag = { x: e.offsetX, y: e.offsetY, ox: kd.ox, oy: kd.oy, moved: false }; });
window.addEventListener("mouseup", (e) => {
  if (drag && !drag.moved && e.target === canvas) {
    const [x, y] = toImage(e.offsetX, e.offsetY);
    clickAt(x, y);
  }
  drag = null;
});
canvas.addEventListener("mousemove", (e) => {
  if (drag) {
    const dx = e.offsetX - drag.x, dy = e.offsetY - drag.y;
    if (Math.abs(dx) + Math.abs(dy) > 3) drag.moved = true;
    if (drag.moved) { kd.ox = drag.ox + dx; kd.oy = drag.oy + dy; }
  }
  kd.cursor = toImage(e.offsetX, e.offsetY);
  $("cursor").textContent = `x ${kd.cursor[0].toFixed(2)}, y ${kd.cursor[1].toFixed(2)} px`;
  if (drag && drag.moved) draw(); else drawLoupe();
});
canvas.addEventListener("wheel", (e) => {
  e.preventDefault();
  zoomAt(e.offsetX, e.offsetY, e.deltaY < 0 ? 1.25 : 0.8);
}, { passive: false });

window.addEventListener("keydown", (e) => {
  if (e.target.tagName === "INPUT" && e.target.type === "number") return;
  const step = 0.25;
  const keys = {
    ArrowLeft: () => (e.shiftKey ? nudge(-step, 0) : setFrame(kd.frame - 1)),
    ArrowRight: () => (e.shiftKey ? nudge(step, 0) : setFrame(kd.frame + 1)),
    ArrowUp: () => (e.shiftKey ? nudge(0, -step) : selectLandmark(kd.landmark - 1)),
    ArrowDown: () => (e.shiftKey ? nudge(0, step) : selectLandmark(kd.landmark + 1)),
    n: () => selectLandmark(kd.landmark + 1),
    f: () => gotoFlag(kd.flagIndex + 1),
    F: () => gotoFlag(kd.flagIndex - 1),
    Delete: deleteClick, Backspace: deleteClick,
    z: undo, r: retrack, e: toggleEstimated, "0": fit,
    l: () => { kd.labels = !kd.labels; draw(); },
    "+": () => zoomAt(canvas.width / 2, canvas.height / 2, 1.25),
    "-": () => zoomAt(canvas.width / 2, canvas.height / 2, 0.8),
  };
  const fn = keys[e.key];
  if (fn) { e.preventDefault(); fn(); }
});

$("prev").onclick = () => setFrame(kd.frame - 1);
$("next").onclick = () => setFrame(kd.frame + 1);
$("slider").oninput = (e) => setFrame(Number(e.target.value));
$("frame").onchange = (e) => setFrame(Number(e.target.value));
$("camera").onchange = (e) => setCamera(Number(e.target.value));
$("fit").onclick = fit;
$("undo").onclick = undo;
$("delete").onclick = deleteClick;
$("retrack").onclick = retrack;
$("estimated").onclick = toggleEstimated;
window.addEventListener("resize", () => { resize(); draw(); });
window.addEventListener("beforeunload", (e) => { if (kd.pending) { e.preventDefault(); e.returnValue = ""; } });

async function main() {
  try {
    kd.info = await api("/api/trial");
    document.title = `kinodigit review: ${kd.info.name}`;
    $("trial-name").textContent = kd.info.name;
    $("n-frames").textContent = kd.info.n_frames - 1;
    $("slider").max = kd.info.n_frames - 1;
    $("frame").max = kd.info.n_frames - 1;
    $("camera").replaceChildren(...kd.info.cameras.map((c, i) => new Option(c.name, i)));
    for (const ring of document.querySelectorAll("#legend [data-status]")) {
      ring.style.borderColor = COLOURS[ring.dataset.status];
    }
    resize();
    await loadClicks();
    await Promise.all(kd.info.cameras.map((_, c) => loadTracks(c)));
    await loadFlagged();
    await setCamera(0);
    kd.ready = true;
    status(`${kd.info.name}: ${kd.info.cameras.length} cameras, ${kd.info.n_frames} frames, `
      + `${kd.clicks.size} clicks, ${kd.flagged.length} flagged runs. Click to set the selected landmark.`);
  } catch (err) {
    status(`could not load the trial: ${err.message}`, true);
  }
}
main();
