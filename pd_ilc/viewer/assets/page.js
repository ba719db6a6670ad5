(function () {
  "use strict";
  const D = JSON.parse(document.getElementById("pd-ilc-data").textContent);
  const SVGNS = "http://www.w3.org/2000/svg";
  const THREE = MeshCat.THREE;
  const viewer = new MeshCat.Viewer(document.getElementById("meshcat-pane"));

  function bytes(s) {
    const bin = atob(s);
    const out = new Uint8Array(bin.length);
    for (let i = 0; i < bin.length; i++) out[i] = bin.charCodeAt(i);
    return out;
  }
  function floats(s) { return new Float32Array(bytes(s).buffer); }
  for (const c of D.commands) viewer.handle_command_bytearray(bytes(c));

  const root = ["meshcat", "pd_ilc"];
  const nNodes = D.nodes.length;
  const armNodes = D.nodes.map(n => viewer.scene_tree.find(root.concat(["arm", n.name])));
  let ghostNodes = [];
  if (D.ghost.opacity > 0) {
    const material = new THREE.MeshPhongMaterial({
      color: D.ghost.colour, transparent: D.ghost.opacity < 1, opacity: D.ghost.opacity,
      depthWrite: false, polygonOffset: true, polygonOffsetFactor: 2,
      polygonOffsetUnits: 2 });  // where arm and ghost coincide, the arm is drawn
    ghostNodes = D.nodes.map(n => {
      const src = viewer.scene_tree.find(root.concat(["arm", n.name, "shape", "<object>"]));
      const node = viewer.scene_tree.find(root.concat(["ghost", n.name]));
      if (src.object.geometry !== undefined) {
        const mesh = new THREE.Mesh(src.object.geometry, material);  // the arm's geometry
        node.find(["shape", "<object>"]).set_object(mesh);
        node.find(["shape"]).set_transform(n.intrinsic);
      }
      return node;
    });
  }
  const desired = floats(D.desired);
  const poses = D.poses.map(floats);
  const errT = floats(D.errT);
  const errors = D.errors.map(floats);
  const nJ = D.joints.length;
  const paths = [];
  for (let j = 0; j < D.nTrials; j++) {
    const name = "trial_" + String(j).padStart(2, "0");
    paths.push(viewer.scene_tree.find(root.concat(["paths", name, "<object>"])));
  }

  const state = {
    trial: D.first, time: 0, playing: true, speed: D.speed, advance: D.advance,
    nTrials: D.nTrials, duration: D.duration, frame: 0, cursorX: 0, ready: false,
    viewer: viewer,
  };
  window.pdIlc = state;

  // poses: linear in position, normalised linear in quaternion, between samples
  const qa = new THREE.Quaternion(), qb = new THREE.Quaternion();
  function place(nodes, data, time) {
    const f = Math.min(Math.max(time / D.duration, 0), 1) * (D.nFrames - 1);
    const i = Math.min(Math.floor(f), D.nFrames - 2 < 0 ? 0 : D.nFrames - 2);
    const a = D.nFrames > 1 ? f - i : 0;
    const i1 = Math.min(i + 1, D.nFrames - 1);
    for (let n = 0; n < nodes.length; n++) {
      const p = (i * nNodes + n) * 7, r = (i1 * nNodes + n) * 7;
      const obj = nodes[n].object;
      obj.position.set(
        data[p] + a * (data[r] - data[p]),
        data[p + 1] + a * (data[r + 1] - data[p + 1]),
        data[p + 2] + a * (data[r + 2] - data[p + 2]));
      qa.set(data[p + 3], data[p + 4], data[p + 5], data[p + 6]);
      qb.set(data[r + 3], data[r + 4], data[r + 5], data[r + 6]);
      qa.slerp(qb, a);
      obj.quaternion.copy(qa);
    }
    return Math.round(f);
  }

  // -- plots ------------------------------------------------------------------------------
  function el(parent, tag, attrs, text) {
    const e = document.createElementNS(SVGNS, tag);
    for (const k in attrs) e.setAttribute(k, attrs[k]);
    if (text !== undefined) e.textContent = text;
    parent.appendChild(e);
    return e;
  }
  function logRange(values) {
    let hi = -Infinity, lo = Infinity;
    for (const v of values) if (v > 0) { hi = Math.max(hi, v); lo = Math.min(lo, v); }
    if (!isFinite(hi)) { hi = 1; lo = 0.1; }
    lo = Math.max(lo, hi * 1e-5);
    let a = Math.floor(Math.log10(lo)), b = Math.ceil(Math.log10(hi));
    if (a === b) a -= 1;
    return [a, b];
  }
  function frame(svg, box, xr, yr, xlabel, ylabel, xticks) {
    const [x0, y0, w, h] = box;
    const X = x => x0 + (x - xr[0]) / (xr[1] - xr[0] || 1) * w;
    const Y = d => y0 + h - (d - yr[0]) / (yr[1] - yr[0]) * h;
    for (let d = yr[0]; d <= yr[1]; d++) {
      el(svg, "line", { x1: x0, x2: x0 + w, y1: Y(d), y2: Y(d), class: "grid" });
      el(svg, "text", { x: x0 - 4, y: Y(d) + 3, "text-anchor": "end" }, "1e" + d);
    }
    for (const x of xticks) {
      el(svg, "line", { x1: X(x), x2: X(x), y1: y0 + h, y2: y0 + h + 3, class: "axis" });
      el(svg, "text", { x: X(x), y: y0 + h + 13, "text-anchor": "middle" }, String(x));
    }
    el(svg, "rect", { x: x0, y: y0, width: w, height: h, fill: "none", class: "axis" });
    el(svg, "text", { x: x0 + w / 2, y: y0 + h + 26, "text-anchor": "middle" }, xlabel);
    el(svg, "text", { x: x0, y: y0 - 5 }, ylabel);
    return [X, Y];
  }
  function ticks(hi, n) {
    const step = Math.pow(10, Math.floor(Math.log10(hi / n || 1)));
    const k = [1, 2, 5, 10].find(m => hi / (m * step) <= n) * step;
    const out = [];
    for (let x = 0; x <= hi + 1e-9; x += k) out.push(Number(x.toPrecision(6)));
    return out;
  }

  const trialsSvg = document.getElementById("pd-ilc-trials");
  const markers = [];
  (function drawTrials() {
    const yr = logRange(D.maxErr);
    const n = D.nTrials;
    const trialTicks = ticks(Math.max(n - 1, 1), 8).filter(x => Number.isInteger(x) && x < n);
    const [X, Y] = frame(trialsSvg, [48, 18, 336, 128], [0, Math.max(n - 1, 1)], yr,
      "trial", "max |e| per trial [rad] (log)", trialTicks);
    const pts = D.maxErr.map((v, j) => X(j) + "," + Y(Math.log10(Math.max(v, 1e-300))));
    el(trialsSvg, "polyline", { points: pts.join(" "), fill: "none", stroke: "#888" });
    for (let j = 0; j < n; j++) {
      const c = el(trialsSvg, "circle", {
        cx: X(j), cy: Y(Math.log10(Math.max(D.maxErr[j], 1e-300))), r: 4,
        fill: D.trialColours[j], stroke: "#000", "stroke-width": 0, style: "cursor:pointer" });
      c.addEventListener("click", () => setTrial(j));
      markers.push(c);
    }
  })();

  const errorSvg = document.getElementById("pd-ilc-error");
  const JOINT_COLOURS = ["#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b",
    "#e377c2", "#7f7f7f", "#bcbd22", "#17becf"];
  let errorLayer = null, cursor = null, errX = null;
  (function drawErrorFrame() {
    let all = [];
    for (const e of errors) all = all.concat(Array.from(e));
    const yr = logRange(all);
    const [X, Y] = frame(errorSvg, [48, 18, 336, 160], [0, D.duration], yr,
      "t [s]", "|e_i|(t) of the shown trial [rad] (log)", ticks(D.duration, 6));
    errX = X;
    errorLayer = el(errorSvg, "g", {});
    const floor = yr[0];
    errorSvg._Y = v => Y(Math.max(Math.log10(Math.max(v, 1e-300)), floor));
    const legend = document.getElementById("pd-ilc-legend");
    D.joints.forEach((name, i) => {
      const item = document.createElement("span");
      const swatch = document.createElement("b");
      swatch.style.background = JOINT_COLOURS[i % 10];
      item.appendChild(swatch);
      item.appendChild(document.createTextNode(name));
      legend.appendChild(item);
    });
    cursor = el(errorSvg, "line", { id: "pd-ilc-cursor", x1: X(0), x2: X(0), y1: 18, y2: 178,
      stroke: "#c00", "stroke-width": 1.5 });
  })();
  function drawError(j) {
    while (errorLayer.firstChild) errorLayer.removeChild(errorLayer.firstChild);
    const e = errors[j];
    for (let i = 0; i < nJ; i++) {
      const pts = [];
      for (let k = 0; k < errT.length; k++) {
        pts.push(errX(errT[k]).toFixed(1) + "," + errorSvg._Y(e[k * nJ + i]).toFixed(1));
      }
      el(errorLayer, "polyline", { points: pts.join(" "), fill: "none",
        stroke: JOINT_COLOURS[i % 10], "stroke-width": 1.2 });
    }
  }

  // -- controls ---------------------------------------------------------------------------
  const trialSelect = document.getElementById("pd-ilc-trial");
  for (let j = 0; j < D.nTrials; j++) {
    const o = document.createElement("option");
    o.value = String(j);
    o.textContent = j + " (beta " + D.beta[j].toPrecision(3) + ")";
    trialSelect.appendChild(o);
  }
  trialSelect.addEventListener("change", () => setTrial(Number(trialSelect.value)));
  const speedSelect = document.getElementById("pd-ilc-speed");
  const speeds = [0.1, 0.25, 0.5, 1, 2, 4];
  if (!speeds.includes(D.speed)) speeds.push(D.speed);
  speeds.sort((a, b) => a - b);
  for (const s of speeds) {
    const o = document.createElement("option");
    o.value = String(s);
    o.textContent = s + "x";
    speedSelect.appendChild(o);
  }
  speedSelect.value = String(D.speed);
  speedSelect.addEventListener("change", () => setSpeed(Number(speedSelect.value)));
  const playButton = document.getElementById("pd-ilc-play");
  playButton.addEventListener("click", () => (state.playing ? pause() : play()));
  const advanceBox = document.getElementById("pd-ilc-advance");
  advanceBox.checked = D.advance;
  advanceBox.addEventListener("change", () => { state.advance = advanceBox.checked; });
  const hud = document.getElementById("pd-ilc-hud");

  function setTrial(j) {
    if (!(j >= 0 && j < D.nTrials)) throw new Error("pdIlc: no trial " + j);
    state.trial = j;
    trialSelect.value = String(j);
    markers.forEach((m, k) => {
      m.setAttribute("r", k === j ? 7 : 4);
      m.setAttribute("stroke-width", k === j ? 2 : 0);
    });
    paths.forEach((p, k) => {
      if (p.object.material) {
        p.object.material.opacity = k === j ? 1.0 : 0.2;
        p.object.material.needsUpdate = true;
      }
    });
    drawError(j);
    show();
  }
  function setSpeed(s) { state.speed = s; speedSelect.value = String(s); }
  function play() { state.playing = true; playButton.textContent = "pause"; last = null; }
  function pause() { state.playing = false; playButton.textContent = "play"; }
  function seek(t) { state.time = Math.min(Math.max(t, 0), D.duration); show(); }
  state.setTrial = setTrial; state.setSpeed = setSpeed; state.play = play;
  state.pause = pause; state.seek = seek;

  function show() {
    state.frame = place(armNodes, poses[state.trial], state.time);
    if (ghostNodes.length) place(ghostNodes, desired, state.time);
    const x = errX(state.time);
    cursor.setAttribute("x1", x);
    cursor.setAttribute("x2", x);
    state.cursorX = x;
    const emax = D.maxErr[state.trial];
    hud.textContent = "trial " + state.trial + "/" + (D.nTrials - 1) +
      "  beta " + D.beta[state.trial].toPrecision(3) +
      "  max|e| " + emax.toExponential(2) + " rad" +
      "  t " + (D.t0 + state.time).toFixed(2) + " s";
    viewer.set_dirty();
  }

  let last = null;
  function tick(now) {
    if (state.playing) {
      if (last !== null) {
        // wall-clock time, but a stalled frame (a slow first render) is not skipped over
        let t = state.time + Math.min((now - last) / 1000, 0.1) * state.speed;
        if (t > D.duration) {
          if (state.advance && (D.loop || state.trial < D.nTrials - 1)) {
            setTrial((state.trial + 1) % D.nTrials);
            t = 0;
          } else if (D.loop) {
            t = 0;
          } else {
            t = D.duration;
            pause();
          }
        }
        state.time = t;
        show();
      }
      last = now;
    } else {
      last = null;
    }
    requestAnimationFrame(tick);
  }
  setTrial(D.first);
  state.ready = true;
  requestAnimationFrame(tick);
})();
