// prix report: renders the JSON embedded in #prix-data. Plain JS, no library, no network.
(function () {
  'use strict';
  var D = JSON.parse(document.getElementById('prix-data').textContent);
  var $ = function (id) { return document.getElementById(id); };
  var SVGNS = 'http://www.w3.org/2000/svg';
  var PALETTE = ['#ffb300', '#e040fb', '#40c4ff', '#ff6e40', '#b2ff59', '#ff4081', '#7c4dff', '#ffd740', '#18ffff', '#ff9e80', '#c6ff00', '#ea80fc'];
  var EXPERT = '#43a047', PDM = '#00e5ff';
  var M = D.metrics, A = D.agents, S = D.scenes, N = S.token.length;

  function esc(s) {
    return String(s == null ? '' : s).replace(/[&<>"']/g, function (c) {
      return { '&': '&amp;', '<': '&lt;', '>': '&gt;', '"': '&quot;', "'": '&#39;' }[c];
    });
  }
  function fin(v) { return typeof v === 'number' && isFinite(v); }
  function fmt(v, d) { return fin(v) ? v.toFixed(d) : 'n/a'; }
  function pct(v) { return fin(v) ? (100 * v).toFixed(2) : 'n/a'; }
  function colour(a) { return PALETTE[a % PALETTE.length]; }
  function el(tag, attrs, parent) {
    var e = document.createElementNS(SVGNS, tag);
    for (var k in attrs) e.setAttribute(k, attrs[k]);
    if (parent) parent.appendChild(e);
    return e;
  }

  // ---------- header and summary ----------
  $('title').textContent = D.title;
  document.title = D.title;
  $('meta').innerHTML = D.meta.map(function (kv) {
    return '<div><dt>' + esc(kv[0]) + '</dt><dd data-meta="' + esc(kv[0]) + '">' + esc(kv[1]) + '</dd></div>';
  }).join('');
  (function () {
    var h = '<table class="grid" id="summary-grid"><tr><th>agent</th><th>' + esc(D.score_name) + '</th>' +
      M.map(function (m) { return '<th>' + esc(m) + '</th>'; }).join('') + '<th>valid</th><th>invalid</th></tr>';
    A.forEach(function (a, ai) {
      var s = a.summary;
      h += '<tr data-agent="' + esc(a.name) + '"><td><span class="sw" style="background:' + colour(ai) + '"></span>' + esc(a.name) +
        '</td><td data-k="score">' + pct(s.score) + '</td>' +
        M.map(function (m) { return '<td data-k="' + esc(m) + '">' + pct(s.metrics ? s.metrics[m] : null) + '</td>'; }).join('') +
        '<td data-k="valid">' + s.valid + '</td><td data-k="invalid">' + s.invalid + '</td></tr>';
    });
    $('summary-table').innerHTML = h + '</table>';
    $('summary-note').textContent = 'Means over valid scenes on the 0-100 scale (sub-scores: mean of per-scene values, n/a skipped); ' +
      'invalid scenes are left out of the means.';
  })();

  // ---------- histograms ----------
  (function () {
    var host = $('hist');
    A.forEach(function (a, ai) {
      var bins = new Array(20).fill(0), total = 0;
      a.score.forEach(function (v) { if (fin(v)) { bins[Math.min(19, Math.max(0, Math.floor(v * 20)))]++; total++; } });
      var W = 260, H = 120, max = Math.max.apply(null, bins.concat([1]));
      var card = document.createElement('div');
      card.className = 'card';
      card.innerHTML = '<div>' + esc(a.name) + ' <span class="note">(' + total + ' scored)</span></div>';
      var svg = el('svg', { width: W, height: H + 22, viewBox: '0 0 ' + W + ' ' + (H + 22), 'data-agent': a.name });
      bins.forEach(function (c, b) {
        var h = (H - 12) * c / max, r = el('rect', { x: b * W / 20 + 1, y: H - h, width: W / 20 - 2, height: h, fill: colour(ai), 'data-count': c }, svg);
        el('title', {}, r).textContent = (b / 20).toFixed(2) + '-' + ((b + 1) / 20).toFixed(2) + ': ' + c + ' scenes';
      });
      el('line', { x1: 0, y1: H, x2: W, y2: H, stroke: '#555' }, svg);
      [0, 0.5, 1].forEach(function (x) { var t = el('text', { x: Math.min(W - 14, x * W), y: H + 14 }, svg); t.textContent = x; });
      var t = el('text', { x: 2, y: 10 }, svg); t.textContent = 'max ' + max;
      card.appendChild(svg);
      host.appendChild(card);
    });
  })();

  // ---------- per scenario kind ----------
  (function () {
    var kinds = Object.keys(A[0].by_kind).sort();
    var h = '<table class="grid" id="kind-grid"><tr><th>kind</th><th>scenes</th>' +
      A.map(function (a) { return '<th>' + esc(a.name) + '</th>'; }).join('') + '</tr>';
    kinds.forEach(function (k) {
      var s0 = A[0].by_kind[k];
      h += '<tr data-kind="' + esc(k) + '"><td>' + esc(k) + '</td><td>' + (s0.valid + s0.invalid) + '</td>' +
        A.map(function (a) { var s = a.by_kind[k]; return '<td data-agent="' + esc(a.name) + '">' + pct(s ? s.score : null) + '</td>'; }).join('') + '</tr>';
    });
    $('kind-table').innerHTML = h + '</table><p class="note">Mean ' + esc(D.score_name) + ' (0-100) per agent over the valid scenes of each kind.</p>';
  })();

  // ---------- training charts ----------
  function lineChart(c) {
    var W = 560, H = 300, L = 54, R = 10, T = 24, B = 34;
    var xs = [], ys = [];
    c.series.forEach(function (s) { s.p.forEach(function (q) { xs.push(q[0]); ys.push(c.log_y ? Math.log10(q[1]) : q[1]); }); });
    var card = document.createElement('div');
    card.className = 'card chart';
    card.innerHTML = '<div>' + esc(c.title) + '</div>';
    if (!xs.length) { card.innerHTML += '<p class="note">no data</p>'; return card; }
    var x0 = Math.min.apply(null, xs), x1 = Math.max.apply(null, xs), y0 = Math.min.apply(null, ys), y1 = Math.max.apply(null, ys);
    if (x1 === x0) x1 = x0 + 1;
    if (y1 === y0) { y0 -= 1; y1 += 1; }
    var X = function (x) { return L + (W - L - R) * (x - x0) / (x1 - x0); };
    var Y = function (y) { return H - B - (H - T - B) * (y - y0) / (y1 - y0); };
    var svg = el('svg', { width: W, height: H, viewBox: '0 0 ' + W + ' ' + H });
    el('rect', { x: L, y: T, width: W - L - R, height: H - T - B, fill: 'none', stroke: '#444' }, svg);
    for (var k = 0; k <= 4; k++) {
      var yv = y0 + (y1 - y0) * k / 4, t = el('text', { x: 4, y: Y(yv) + 4 }, svg);
      t.textContent = c.log_y ? Number(Math.pow(10, yv).toPrecision(3)) : Number(yv.toPrecision(3));
      el('line', { x1: L, x2: W - R, y1: Y(yv), y2: Y(yv), stroke: '#333' }, svg);
      var xv = x0 + (x1 - x0) * k / 4, u = el('text', { x: X(xv) - 10, y: H - B + 14 }, svg);
      u.textContent = Number(xv.toPrecision(3));
    }
    var xl = el('text', { x: W / 2, y: H - 4 }, svg); xl.textContent = c.x + (c.log_y ? '   (log y)' : '');
    var legend = document.createElement('div');
    legend.className = 'toggles';
    c.series.forEach(function (s, si) {
      var col = PALETTE[si % PALETTE.length];
      var d = s.p.map(function (q, i) { return (i ? 'L' : 'M') + X(q[0]).toFixed(1) + ' ' + Y(c.log_y ? Math.log10(q[1]) : q[1]).toFixed(1); }).join('');
      el('path', { d: d, fill: 'none', stroke: col, 'stroke-width': 1.6 }, svg);
      if (s.p.length < 40) s.p.forEach(function (q) { el('circle', { cx: X(q[0]), cy: Y(c.log_y ? Math.log10(q[1]) : q[1]), r: 2.5, fill: col }, svg); });
      legend.innerHTML += '<span><span class="sw" style="background:' + col + '"></span>' + esc(s.name) +
        ' <span class="note">' + Number(s.p[s.p.length - 1][1].toPrecision(4)) + '</span></span>';
    });
    card.appendChild(svg);
    card.appendChild(legend);
    return card;
  }
  if (D.charts && D.charts.length) {
    $('training').hidden = false;
    D.charts.forEach(function (c) { $('charts').appendChild(lineChart(c)); });
  }

  // ---------- scene table ----------
  var hasWeather = S.weather.some(function (w) { return w; });
  var COLS = [
    { k: 'idx', h: '#', v: function (r) { return r.i; } },
    { k: 'token', h: 'token', t: 1, v: function (r) { return S.token[r.i]; } },
    { k: 'kind', h: 'kind', t: 1, v: function (r) { return S.kind[r.i]; } }
  ];
  if (hasWeather) COLS.push({ k: 'weather', h: 'weather', t: 1, v: function (r) { return S.weather[r.i]; } });
  COLS.push({ k: 'agent', h: 'agent', t: 1, v: function (r) { return A[r.a].name; } });
  COLS.push({ k: 'score', h: D.score_name, num: 3, v: function (r) { return A[r.a].score[r.i]; } });
  M.forEach(function (m) { COLS.push({ k: m, h: m, num: m === 'EP' ? 3 : 2, sub: 1, v: function (r) { return A[r.a].m[m][r.i]; } }); });
  COLS.push({ k: 'pdm', h: 'PDM-Closed', num: 3, v: function (r) { return A[r.a].pdm[r.i]; } });
  COLS.push({ k: 'pic', h: 'pic', t: 1, v: function (r) { return D.details[r.i] ? 1 : 0; } });
  COLS.push({ k: 'reason', h: 'first failure', t: 1, v: function (r) { return A[r.a].reason[r.i]; } });

  var ALL = [];
  for (var ai = 0; ai < A.length; ai++) for (var i = 0; i < N; i++) ALL.push({ i: i, a: ai });
  var rows = ALL.slice(), sortCol = null, sortDir = 1, cur = -1;

  function options(sel, vals, labels) {
    sel.innerHTML = vals.map(function (v, k) { return '<option value="' + esc(v) + '">' + esc(labels ? labels[k] : v) + '</option>'; }).join('');
  }
  function uniq(a) { return Array.from(new Set(a)).sort(); }
  options($('f-agent'), [''].concat(A.map(function (a, k) { return String(k); })), ['all'].concat(A.map(function (a) { return a.name; })));
  options($('f-kind'), [''].concat(uniq(S.kind)), ['all'].concat(uniq(S.kind)));
  if (hasWeather) options($('f-weather'), [''].concat(uniq(S.weather)), ['all'].concat(uniq(S.weather)));
  else $('f-weather').parentNode.hidden = true;
  options($('f-failed'), ['', 'any', 'none', 'invalid'].concat(M), ['all', 'any sub-score', 'none (passed)', 'invalid'].concat(M.map(function (m) { return m + ' failed'; })));
  $('picture-rule').textContent = D.picture_rule ? 'Pictures: ' + D.picture_rule + '.' : '';

  function applyFilters() {
    var fa = $('f-agent').value, fk = $('f-kind').value, fw = $('f-weather').value, ff = $('f-failed').value;
    var ft = $('f-token').value.trim().toLowerCase(), fp = $('f-pictures').checked, mi = M.indexOf(ff);
    rows = ALL.filter(function (r) {
      if (fa !== '' && r.a !== +fa) return false;
      if (fk && S.kind[r.i] !== fk) return false;
      if (fw && S.weather[r.i] !== fw) return false;
      if (ft && S.token[r.i].toLowerCase().indexOf(ft) < 0) return false;
      if (fp && !D.details[r.i]) return false;
      var ag = A[r.a], mask = ag.failed[r.i];
      if (ff === 'any') return ag.valid[r.i] && mask !== 0;
      if (ff === 'none') return ag.valid[r.i] && mask === 0;
      if (ff === 'invalid') return !ag.valid[r.i];
      if (mi >= 0) return (mask & (1 << mi)) !== 0;
      return true;
    });
    sortRows();
  }
  function sortRows() {
    if (sortCol) {
      var c = sortCol;
      rows.sort(function (p, q) {
        var a = c.v(p), b = c.v(q), na = a == null || a === '' || (typeof a === 'number' && !isFinite(a)), nb = b == null || b === '' || (typeof b === 'number' && !isFinite(b));
        if (na || nb) return na === nb ? (p.a - q.a || p.i - q.i) : (na ? 1 : -1);   // n/a last either way
        var d = typeof a === 'number' ? a - b : String(a).localeCompare(String(b));
        return d ? d * sortDir : (p.a - q.a || p.i - q.i);
      });
    }
    cur = -1;
    $('count').textContent = rows.length + ' of ' + ALL.length + ' rows';
    $('count').setAttribute('data-rows', rows.length);
    $('table-wrap').style.height = Math.max(120, Math.min(window.innerHeight * 0.62, (rows.length + 1) * ROW_H + 8)) + 'px';
    $('table-wrap').scrollTop = 0;
    render(true);
  }
  $('thead').innerHTML = COLS.map(function (c) { return '<th data-col="' + c.k + '" class="' + (c.t ? 't' : '') + '">' + esc(c.h) + '</th>'; }).join('');
  Array.prototype.forEach.call($('thead').children, function (th, k) {
    th.addEventListener('click', function () {
      var c = COLS[k];
      if (sortCol === c) sortDir = -sortDir; else { sortCol = c; sortDir = c.t ? 1 : 1; }
      Array.prototype.forEach.call($('thead').children, function (x) { x.classList.remove('s-asc', 's-desc'); });
      th.classList.add(sortDir > 0 ? 's-asc' : 's-desc');
      sortRows();
    });
  });
  ['f-agent', 'f-kind', 'f-weather', 'f-failed', 'f-pictures'].forEach(function (id) { $(id).addEventListener('change', applyFilters); });
  $('f-token').addEventListener('input', applyFilters);

  var ROW_H = 27, wrap = $('table-wrap'), pending = false, lastStart = -1;
  function cell(c, r) {
    var v = c.v(r);
    if (c.k === 'pic') return '<td class="t pic">' + (v ? '&#9632;' : '') + '</td>';
    if (c.t) return '<td class="t" title="' + esc(v) + '">' + esc(v) + '</td>';
    if (c.k === 'idx') return '<td>' + v + '</td>';
    if (!fin(v)) return '<td class="na">n/a</td>';
    var cls = c.sub ? (v === 0 ? 'bad' : (v < 1 ? 'half' : '')) : '';
    return '<td class="' + cls + '">' + v.toFixed(c.num) + '</td>';
  }
  function render(force) {
    var start = Math.max(0, Math.floor(wrap.scrollTop / ROW_H) - 10);
    var count = Math.ceil(wrap.clientHeight / ROW_H) + 20;
    if (!force && start === lastStart) return;
    lastStart = start;
    var end = Math.min(rows.length, start + count), h = [];
    h.push('<tr style="height:' + (start * ROW_H) + 'px"></tr>');
    for (var k = start; k < end; k++) {
      var r = rows[k];
      h.push('<tr class="r' + (k === cur ? ' cur' : '') + '" data-pos="' + k + '" data-scene="' + r.i + '" data-agent="' + esc(A[r.a].name) + '">' +
        COLS.map(function (c) { return cell(c, r); }).join('') + '</tr>');
    }
    h.push('<tr style="height:' + ((rows.length - end) * ROW_H) + 'px"></tr>');
    $('tbody').innerHTML = h.join('');
  }
  wrap.addEventListener('scroll', function () {
    if (pending) return;
    pending = true;
    requestAnimationFrame(function () { pending = false; render(false); });
  });
  $('tbody').addEventListener('click', function (e) {
    var tr = e.target.closest('tr.r');
    if (tr) openRow(+tr.getAttribute('data-pos'));
  });
  function ensureVisible(pos) {
    var top = pos * ROW_H + ROW_H;  // + header
    if (top < wrap.scrollTop + ROW_H || top > wrap.scrollTop + wrap.clientHeight - ROW_H) wrap.scrollTop = Math.max(0, top - wrap.clientHeight / 2);
    render(true);
  }

  // ---------- scene view ----------
  function openRow(pos) {
    if (pos < 0 || pos >= rows.length) return;
    cur = pos;
    ensureVisible(pos);
    showScene(rows[pos].i, rows[pos].a);
  }
  function step(dir) {
    if (!rows.length) return;
    var p = cur < 0 ? (dir > 0 ? -1 : rows.length) : cur, scene = cur >= 0 ? rows[cur].i : -1;
    do { p += dir; } while (p >= 0 && p < rows.length && rows[p].i === scene);
    if (p >= 0 && p < rows.length) openRow(p);
  }
  function closeView() { $('view').hidden = true; wrap.focus(); }
  $('v-close').addEventListener('click', closeView);
  $('v-prev').addEventListener('click', function () { step(-1); });
  $('v-next').addEventListener('click', function () { step(1); });
  $('view').addEventListener('click', function (e) { if (e.target === $('view')) closeView(); });
  document.addEventListener('keydown', function (e) {
    var open = !$('view').hidden, t = e.target;
    // Typing in the filters is not navigation; in the scene view every key is.
    if (!open && (t.tagName === 'SELECT' || (t.tagName === 'INPUT' && t.type !== 'checkbox'))) return;
    if (e.key === 'Escape' && open) { closeView(); e.preventDefault(); }
    else if (e.key === 'j' || e.key === 'ArrowDown' || (open && e.key === 'ArrowRight')) { step(1); e.preventDefault(); }
    else if (e.key === 'k' || e.key === 'ArrowUp' || (open && e.key === 'ArrowLeft')) { step(-1); e.preventDefault(); }
    else if (e.key === 'Enter' && !open) { openRow(cur < 0 ? 0 : cur); e.preventDefault(); }
  });

  var shown = { expert: true, pdm: true, futures: true };
  function isShown(key) { return shown[key] !== false; }

  function showScene(i, focusAgent) {
    var det = D.details[i];
    $('view').hidden = false;
    $('view').setAttribute('data-scene', i);
    $('v-title').innerHTML = 'scene ' + i + ' &middot; <span id="v-token">' + esc(S.token[i]) + '</span> &middot; ' + esc(S.kind[i]) +
      (S.weather[i] ? ' &middot; ' + esc(S.weather[i]) : '') + (det ? '<span class="tag">' + (det.worst ? 'lowest-scored' : 'sampled') + '</span>' : '');
    var h = '<table class="grid" id="v-scores"><tr><th>agent</th><th>' + esc(D.score_name) + '</th>' +
      M.map(function (m) { return '<th>' + m + '</th>'; }).join('') + '<th>PDM-Closed</th><th>EP raw (m)</th></tr>';
    var fails = '';
    A.forEach(function (a, k) {
      var fl = [];
      if (!a.valid[i]) fl.push(esc(a.reason[i]));
      else if (det && det.bev && det.bev.agents[k] && det.bev.agents[k].failures)
        fl = det.bev.agents[k].failures.map(function (f) { return '<b>' + esc(f.m) + '</b>: ' + esc(f.text); });
      else if (a.reason[i]) fl.push(esc(a.reason[i]));
      h += '<tr data-agent="' + esc(a.name) + '"' + (k === focusAgent ? ' style="outline:1px solid #4fc3f7"' : '') + '><td><span class="sw" style="background:' + colour(k) + '"></span>' + esc(a.name) +
        '</td><td>' + fmt(a.score[i], 3) + '</td>' + M.map(function (m) { return '<td>' + fmt(a.m[m][i], m === 'EP' ? 3 : 2) + '</td>'; }).join('') +
        '<td>' + fmt(a.pdm[i], 3) + '</td><td>' + fmt(a.ep_raw[i], 1) + '</td></tr>';
      fails += '<div class="fail-agent"><span class="sw" style="background:' + colour(k) + '"></span>' + esc(a.name) + ': ' +
        (fl.length ? '<ul class="fails"><li>' + fl.join('</li><li>') + '</li></ul>' : '<span class="note">no failed sub-score</span>') + '</div>';
    });
    h += '</table><div id="v-fails">' + fails + '</div>';
    var scores = h;
    h = '';
    if (!det) {
      h = scores;
      h += '<p class="note" id="v-nopic">No pictures for this scene. ' + esc(D.picture_rule || '') + '; the number of picture scenes is set by <code>--report-images</code> / <code>--report-sample</code>.</p>';
      $('v-body').innerHTML = h;
      return;
    }
    if (det.error) { $('v-body').innerHTML = scores + '<p class="note">' + esc(det.error) + '</p>'; return; }
    h += '<div class="toggles" id="v-toggles">';
    A.forEach(function (a, k) { h += '<label><input type="checkbox" data-key="a' + k + '"' + (isShown('a' + k) ? ' checked' : '') + '><span class="sw" style="background:' + colour(k) + '"></span>' + esc(a.name) + '</label>'; });
    h += '<label><input type="checkbox" data-key="expert"' + (isShown('expert') ? ' checked' : '') + '><span class="sw" style="background:' + EXPERT + '"></span>expert (log)</label>';
    h += '<label><input type="checkbox" data-key="pdm"' + (isShown('pdm') ? ' checked' : '') + '><span class="sw" style="background:' + PDM + '"></span>PDM-Closed</label>';
    h += '<label><input type="checkbox" data-key="futures"' + (isShown('futures') ? ' checked' : '') + '>agents\' futures</label></div>';
    h += '<div class="cams" id="v-cams"></div><div class="vgrid"><div id="v-bev"></div><div>' + scores + '<div class="note" id="v-legend"></div></div></div>';
    $('v-body').innerHTML = h;
    Array.prototype.forEach.call($('v-toggles').querySelectorAll('input'), function (cb) {
      cb.addEventListener('change', function () { shown[cb.getAttribute('data-key')] = cb.checked; drawScene(det); });
    });
    drawScene(det);
  }

  function drawScene(det) {
    // cameras
    var cams = $('v-cams');
    cams.innerHTML = '';
    if (!det.cameras || !det.cameras.length) cams.innerHTML = '<p class="note" id="v-noimg">No camera images: ' + esc(det.no_images || 'none in this scene') + '</p>';
    (det.cameras || []).forEach(function (c) {
      var d = document.createElement('div');
      d.className = 'cam';
      d.style.aspectRatio = c.w + ' / ' + c.h;
      var img = document.createElement('img');
      img.src = c.src; img.alt = c.name;
      img.onerror = function () { d.innerHTML = '<div class="note" style="width:' + c.w + 'px;height:' + c.h + 'px;border:1px dashed #555">image missing: ' + esc(c.src) + '</div>'; };
      d.appendChild(img);
      var svg = el('svg', { viewBox: '0 0 ' + c.w + ' ' + c.h, preserveAspectRatio: 'none' });
      var draw = function (key, name, col) {
        if (!isShown(key) || !c.lines[name]) return;
        c.lines[name].forEach(function (l) {
          el('polyline', { points: l.map(function (p) { return p[0] + ',' + p[1]; }).join(' '), fill: 'none', stroke: col, 'stroke-width': 2.2, 'stroke-linejoin': 'round', 'data-traj': name }, svg);
        });
      };
      draw('expert', 'expert', EXPERT);
      A.forEach(function (a, k) { draw('a' + k, a.name, colour(k)); });
      d.appendChild(svg);
      var lbl = document.createElement('span'); lbl.className = 'lbl'; lbl.textContent = c.name; d.appendChild(lbl);
      cams.appendChild(d);
    });
    // BEV: ego frame (x forward, y left) -> svg (X = -y, Y = -x)
    var b = det.bev, host = $('v-bev');
    host.innerHTML = '';
    var pts = [[0, 0]];
    (b.pdm || []).forEach(function (p) { pts.push(p); });
    (b.expert || []).forEach(function (p) { pts.push(p); });
    b.agents.forEach(function (a) { (a.sim || []).forEach(function (p) { pts.push(p); }); (a.plan || []).forEach(function (p) { pts.push(p); }); });
    var minx = Infinity, maxx = -Infinity, miny = Infinity, maxy = -Infinity;
    pts.forEach(function (p) { minx = Math.min(minx, p[0]); maxx = Math.max(maxx, p[0]); miny = Math.min(miny, p[1]); maxy = Math.max(maxy, p[1]); });
    var cx = (minx + maxx) / 2, cy = (miny + maxy) / 2, half = Math.max(22, (maxx - minx) / 2 + 12, (maxy - miny) / 2 + 12);
    var svg = el('svg', { class: 'bev', viewBox: (-(cy) - half) + ' ' + (-(cx) - half) + ' ' + (2 * half) + ' ' + (2 * half), id: 'bev-svg' });
    var P = function (p) { return (-p[1]).toFixed(2) + ',' + (-p[0]).toFixed(2); };
    var poly = function (ring, attrs, closed) {
      if (!ring || ring.length < 2) return null;
      attrs.points = ring.map(P).join(' ');
      return el(closed ? 'polygon' : 'polyline', attrs, svg);
    };
    var sw = half / 300;  // stroke width in metres for a ~1 px line
    var fills = { road: '#4a4d52', intersection: '#55585e', carpark: '#4d4a5e', walkway: '#6a7878', lane_area: 'none' };
    b.map.forEach(function (m) {
      if (m.c && fills[m.l] !== undefined) poly(m.p, { fill: fills[m.l], stroke: m.l === 'lane_area' ? '#777' : 'none', 'stroke-width': sw }, true);
    });
    b.map.forEach(function (m) {
      if (m.l === 'crosswalk') poly(m.p, { fill: 'none', stroke: '#ccc', 'stroke-width': sw }, true);
      else if (m.l === 'lane') poly(m.p, { fill: 'none', stroke: '#6d7178', 'stroke-width': sw, 'stroke-dasharray': 4 * sw + ' ' + 4 * sw }, false);
      else if (m.l === 'marking' || m.l === 'marking_yellow') poly(m.p, { fill: 'none', stroke: m.l === 'marking' ? '#aaa' : '#9c8a4a', 'stroke-width': sw }, false);
    });
    poly(b.route, { fill: 'none', stroke: '#66bb6a', 'stroke-width': 2 * sw, opacity: 0.6 }, false);
    var typeCol = { vehicle: '#2e8ce6', pedestrian: '#e64a3c', bicycle: '#c83cc8', red_light: '#ff1744' };
    (b.objects || []).forEach(function (o) {
      var col = typeCol[o.type] || '#ffa000';
      if (o.type === 'red_light') poly(o.p, { fill: 'none', stroke: col, 'stroke-width': 3 * sw }, true);
      else { var g = poly(o.p, { fill: col, stroke: '#111', 'stroke-width': sw, 'data-id': o.id }, true); if (g) el('title', {}, g).textContent = o.type + ' ' + o.id; }
      if (isShown('futures') && o.f && o.f.length > 1) poly(o.f, { fill: 'none', stroke: col, 'stroke-width': 1.5 * sw, 'stroke-dasharray': 3 * sw + ' ' + 3 * sw, opacity: 0.8 }, false);
    });
    poly(b.ego, { fill: '#3cdc3c', stroke: '#fff', 'stroke-width': sw }, true);
    if (isShown('pdm')) poly(b.pdm, { fill: 'none', stroke: PDM, 'stroke-width': 2 * sw, 'data-traj': 'pdm' }, false);
    var dots = function (ps, col, key) { (ps || []).forEach(function (p) { el('circle', { cx: -p[1], cy: -p[0], r: 3 * sw, fill: col, 'data-traj': key }, svg); }); };
    if (isShown('expert') && b.expert.length) { poly([[0, 0]].concat(b.expert), { fill: 'none', stroke: EXPERT, 'stroke-width': 2 * sw, 'stroke-dasharray': 6 * sw + ' ' + 3 * sw, 'data-traj': 'expert' }, false); dots(b.expert, EXPERT, 'expert'); }
    var legend = [];
    b.agents.forEach(function (a, k) {
      if (!isShown('a' + k) || a.invalid) return;
      poly(a.sim, { fill: 'none', stroke: colour(k), 'stroke-width': 2.4 * sw, 'data-traj': a.name }, false);
      dots(a.plan, colour(k), a.name);
      (a.failures || []).forEach(function (f) {
        if (!f.ego) return;
        poly(f.ego, { fill: 'none', stroke: '#ff1744', 'stroke-width': 2 * sw, 'data-fail': f.m }, true);
        if (f.obj) poly(f.obj, { fill: 'none', stroke: '#ff1744', 'stroke-width': 3 * sw, 'stroke-dasharray': 2 * sw + ' ' + 2 * sw }, true);
        var c0 = f.ego[0], t = el('text', { x: -c0[1] + 2 * sw, y: -c0[0], fill: '#ff8a80', style: 'font-size:' + (12 * sw) + 'px;fill:#ff8a80' }, svg);
        t.textContent = f.m + ' ' + (f.step * 0.1).toFixed(1) + ' s';
      });
      legend.push('<div><span class="sw" style="background:' + colour(k) + '"></span>' + esc(a.name) + ': simulated 4 s (line), ' + (a.plan_source === 'planned' ? 'planned poses' : 'simulated poses at 0.5 s') + ' (dots)</div>');
    });
    host.appendChild(svg);
    $('v-legend').innerHTML = legend.join('') +
      '<div><span class="sw" style="background:' + EXPERT + '"></span>expert: logged future (dashed)</div>' +
      '<div><span class="sw" style="background:' + PDM + '"></span>PDM-Closed: reference trajectory</div>' +
      '<div><span class="sw" style="background:#ff1744"></span>ego box (and object) where a sub-score failed</div>' +
      '<div>boxes: vehicles blue, pedestrians red, cyclists magenta, static objects orange; dashed: their next 4 s; route green; ego at the origin, driving up.</div>';
  }

  applyFilters();
  window.prixReport = { data: D, rows: function () { return rows; }, open: openRow };
})();
