"use strict";
const D = JSON.parse(document.getElementById("data").textContent);
const $ = (id) => document.getElementById(id);
const txt = (s) => document.createTextNode(String(s));
function cell(tr, v, left, tag) {
  const td = document.createElement(tag || "td");
  if (left) td.className = "l";
  td.appendChild(txt(v));
  tr.appendChild(td);
  return td;
}
const f1 = (x) => (typeof x === "number" ? x.toFixed(1) : x);

$("meta").appendChild(txt(D.meta.map((m) => m[0] + ": " + m[1]).join(" · ")));
(function summary() {
  const t = $("summary");
  const cols = ["agent", "scenes", "CLS", "Driving Score", "success %", "route completion %", "efficiency", "comfort %", "failed", "infractions"];
  const h = document.createElement("tr");
  cols.forEach((c, i) => cell(h, c, i === 0 || i === 9, "th"));
  t.appendChild(h);
  D.agents.forEach((a) => {
    const tr = document.createElement("tr");
    const s = a.summary;
    [a.name, s.scenes, f1(s.cls), f1(s.driving_score), f1(s.success_rate), f1(s.route_completion), f1(s.efficiency), f1(s.comfort), s.failed,
     Object.entries(s.infractions).map((e) => e[0] + " " + e[1]).join(", ")].forEach((v, i) => cell(tr, v, i === 0 || i === 9));
    t.appendChild(tr);
  });
})();

(function routes() {
  const t = $("routes");
  const cols = ["agent", "token", "scenario", "CLS", "DS", "RC %", "first infraction", "failure"];
  let rows = [];
  D.agents.forEach((a) => a.routes.forEach((r) => rows.push([a.name, r.token, r.scenario, r.cls, r.ds, r.rc, r.first, r.failure])));
  let key = 3, dir = 1;
  function draw() {
    while (t.firstChild) t.removeChild(t.firstChild);
    const h = document.createElement("tr");
    cols.forEach((c, i) => {
      const th = cell(h, c, i < 3 || i > 5, "th");
      th.onclick = () => { dir = key === i ? -dir : 1; key = i; draw(); };
    });
    t.appendChild(h);
    rows.sort((x, y) => (x[key] < y[key] ? -dir : x[key] > y[key] ? dir : 0));
    rows.forEach((r) => {
      const tr = document.createElement("tr");
      r.forEach((v, i) => cell(tr, i >= 3 && i <= 5 ? f1(v) : v, i < 3 || i > 5));
      t.appendChild(tr);
    });
  }
  draw();
})();

let R = null, timer = null;
const pick = $("pick");
D.replays.forEach((r, i) => {
  const o = document.createElement("option");
  o.value = i;
  o.appendChild(txt(r.agent + " · " + r.scenario + " · " + r.token + " · CLS " + f1(r.cls) + " · DS " + f1(r.ds)));
  pick.appendChild(o);
});
function choose(i) {
  R = D.replays[i];
  if (!R) return;
  $("t").max = R.steps.length - 1;
  $("t").value = 0;
  render(0);
}
pick.onchange = () => choose(+pick.value);
$("t").oninput = () => render(+$("t").value);
$("play").onclick = () => {
  if (timer) { clearInterval(timer); timer = null; $("play").textContent = "play"; return; }
  $("play").textContent = "pause";
  timer = setInterval(() => {
    const t = $("t");
    if (+t.value >= +t.max) { clearInterval(timer); timer = null; $("play").textContent = "play"; return; }
    t.value = +t.value + 1;
    render(+t.value);
  }, 100);
};

function render(k) {
  const c = $("bev"), g = c.getContext("2d");
  const s = R.steps[k], ex = s[0], ey = s[1], eh = s[2];
  const S = 5;  // px per metre; heading-up on the ego
  g.setTransform(1, 0, 0, 1, 0, 0);
  g.fillStyle = "#e8efe4";
  g.fillRect(0, 0, c.width, c.height);
  const ch = Math.cos(-eh + Math.PI / 2), sh = Math.sin(-eh + Math.PI / 2);
  const P = (x, y) => {
    const dx = x - ex, dy = y - ey;
    return [c.width / 2 - S * (ch * dx - sh * dy), c.height * 0.7 - S * (sh * dx + ch * dy)];
  };
  const poly = (pts, fill, stroke) => {
    g.beginPath();
    for (let i = 0; i < pts.length; i += 2) {
      const p = P(pts[i], pts[i + 1]);
      i ? g.lineTo(p[0], p[1]) : g.moveTo(p[0], p[1]);
    }
    g.closePath();
    if (fill) { g.fillStyle = fill; g.fill(); }
    if (stroke) { g.strokeStyle = stroke; g.stroke(); }
  };
  const line = (pts, stroke, w) => {
    g.beginPath();
    for (let i = 0; i < pts.length; i += 2) {
      const p = P(pts[i], pts[i + 1]);
      i ? g.lineTo(p[0], p[1]) : g.moveTo(p[0], p[1]);
    }
    g.strokeStyle = stroke;
    g.lineWidth = w || 1;
    g.stroke();
    g.lineWidth = 1;
  };
  const box = (x, y, h, l, w, fill) => {
    const cx = Math.cos(h), sx = Math.sin(h), pts = [];
    [[l / 2, w / 2], [-l / 2, w / 2], [-l / 2, -w / 2], [l / 2, -w / 2]].forEach((q) => pts.push(x + cx * q[0] - sx * q[1], y + sx * q[0] + cx * q[1]));
    poly(pts, fill, "#333");
  };
  R.polys.forEach((p) => poly(p, "#c9c9c9", null));
  R.lines.forEach((l) => line(l, "#f4f4f4", 1));
  (s[5] || []).forEach((i) => poly(R.lights[i], "rgba(220,0,0,0.45)", null));
  const track = [];
  for (let i = 0; i <= k; ++i) track.push(R.steps[i][0], R.steps[i][1]);
  line(track, "#1f5fd0", 2);
  let plan = null;
  R.plans.forEach((p) => { if (p[0] <= k) plan = p[1]; });
  if (plan) line(plan, "#ff8c00", 3);
  const col = ["#777", "#2a9d3a", "#2a9d3a", "#8b5a2b"];
  s[4].forEach((a) => box(a[0], a[1], a[2], a[3], a[4], col[a[5]] || "#777"));
  const r2c = 1.461;
  box(ex + r2c * Math.cos(eh), ey + r2c * Math.sin(eh), eh, 5.176, 2.297, "#1f5fd0");
  g.strokeStyle = "#d00";
  g.lineWidth = 3;
  R.infractions.forEach((x) => {
    if (x.step > k) return;
    const p = P(x.x, x.y);
    g.beginPath(); g.moveTo(p[0] - 7, p[1] - 7); g.lineTo(p[0] + 7, p[1] + 7); g.moveTo(p[0] + 7, p[1] - 7); g.lineTo(p[0] - 7, p[1] + 7); g.stroke();
  });
  g.lineWidth = 1;
  let frame = null;
  R.frames.forEach((f) => { if (f[0] <= k) frame = f[1]; });
  if (frame) $("cam").src = frame;
  $("tl").textContent = "t = " + (k / 10).toFixed(1) + " s, " + s[3].toFixed(1) + " m/s";
  const info = $("info");
  while (info.firstChild) info.removeChild(info.firstChild);
  R.infractions.filter((x) => x.step <= k).forEach((x) => {
    const d = document.createElement("div");
    d.className = "inf";
    d.appendChild(txt(x.t.toFixed(1) + " s: " + x.kind + " — " + x.object));
    info.appendChild(d);
  });
}
if (D.replays.length) choose(0);
