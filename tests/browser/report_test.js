#!/usr/bin/env node
// Drives Debian's chromium (headless, through puppeteer-core) over real prix reports opened from
// file://: no console errors or failed requests, the numbers shown equal summary.json and
// scenes.csv, sorting, filtering, the scene view, toggles and keyboard navigation work, and
// screenshots of the summary and of a scene view are written.
//
//   node tests/browser/report_test.js --prix build/prix --test-report build/test_report \
//        --source . --work build/report-browser [--screenshots DIR]
'use strict';
const fs = require('fs');
const path = require('path');
const { execFileSync } = require('child_process');

const args = {};
for (let i = 2; i < process.argv.length; i += 2) args[process.argv[i].replace(/^--/, '')] = process.argv[i + 1];
for (const k of ['prix', 'test-report', 'source', 'work'])
  if (!args[k]) { console.error('report_test: --' + k + ' is required'); process.exit(2); }
const CHROMIUM = process.env.PRIX_CHROMIUM || '/usr/bin/chromium';
if (!fs.existsSync(CHROMIUM)) { console.error('report_test: ' + CHROMIUM + ' not found: run scripts/setup.sh (apt-get install chromium)'); process.exit(1); }
let puppeteer;
try { puppeteer = require(path.join(__dirname, 'node_modules', 'puppeteer-core')); } catch (e) {
  console.error('report_test: puppeteer-core not installed: run scripts/setup.sh (npm ci in tests/browser)'); process.exit(1);
}

const t0 = Date.now();
let failures = 0, checks = 0;
function ok(cond, what) { checks++; if (!cond) { failures++; console.error('FAIL: ' + what); } }
function eq(a, b, what) { ok(a === b, what + ': got ' + JSON.stringify(a) + ', want ' + JSON.stringify(b)); }
function run(cmd, argv, env) {
  execFileSync(cmd, argv, { stdio: ['ignore', 'pipe', 'inherit'], env: Object.assign({}, process.env, env || {}) });
}

function readCsv(file) {
  const text = fs.readFileSync(file, 'utf8'), rows = [];
  let row = [], f = '', q = false;
  for (let i = 0; i < text.length; i++) {
    const c = text[i];
    if (q) { if (c === '"' && text[i + 1] === '"') { f += '"'; i++; } else if (c === '"') q = false; else f += c; }
    else if (c === '"') q = true;
    else if (c === ',') { row.push(f); f = ''; }
    else if (c === '\n') { row.push(f); rows.push(row); row = []; f = ''; }
    else f += c;
  }
  const hdr = rows.shift();
  return rows.map(r => { const o = {}; hdr.forEach((h, k) => { o[h] = r[k]; }); return o; });
}
const num = s => (s === '' || s === undefined ? null : Number(s));
const fix = (v, d) => (v === null || !isFinite(v) ? 'n/a' : v.toFixed(d));
const pct = v => (v === null || v === undefined || !isFinite(v) ? 'n/a' : (100 * v).toFixed(2));
// The oracle of "failed": a multiplier below 1 or a weighted sub-score at 0, read off scenes.csv.
const MULTIPLIERS = ['NC', 'DAC', 'DDC', 'TLC'], WEIGHTED = ['TTC', 'EP', 'C', 'LK', 'HC', 'EC'];
const failedNames = r => {
  const out = new Set();
  if (r.valid !== '1') return out;
  MULTIPLIERS.forEach(m => { if (r[m] !== undefined && r[m] !== '' && Number(r[m]) < 1) out.add(m); });
  WEIGHTED.forEach(m => { if (r[m] !== undefined && r[m] !== '' && Number(r[m]) === 0) out.add(m); });
  return out;
};

// ---------- the reports ----------
const W = path.resolve(args.work);
fs.rmSync(W, { recursive: true, force: true });
fs.mkdirSync(W, { recursive: true });
const prix = path.resolve(args.prix), src = path.resolve(args.source);
// 1. golden cases through `prix eval` (no cameras: BEV only)
run(prix, ['eval', '--cases', path.join(src, 'tests/fixtures/golden/navsim-v1.1'), '--out', path.join(W, 'cases'), '--no-progress']);
// 1b. the v2.2 golden cases under EPDMS (sub-scores TLC/LK/HC, EC n/a)
run(prix, ['eval', '--cases', path.join(src, 'tests/fixtures/golden/navsim-v2.2'), '--metric', 'epdms', '--out', path.join(W, 'cases22'), '--no-progress']);
// 2. a tiny world through `prix eval` (cameras; few picture scenes so that some have none)
run(prix, ['world', 'generate', '--config', path.join(src, 'configs/world/default.yaml'), '--scenes', '14', '--seed', '4',
  '--out', path.join(W, 'world'), '--no-progress']);
run(prix, ['eval', '--data', 'world:' + path.join(W, 'world'), '--split', 'train', '--agent', 'constant-velocity', '--out',
  path.join(W, 'eval'), '--report-images', '3', '--report-sample', '2', '--no-progress']);
// 3. three agents and training charts (the demo's page), written by the report's own test
run(path.resolve(args['test-report']), ['--gtest_filter=Report.WorldMultiAgentWithImagesAndCharts'], { PRIX_REPORT_OUT: path.join(W, 'multi') });
// 4. hostile names (issue 35): tokens and agent names that end or re-mode the data's <script>
run(path.resolve(args['test-report']), ['--gtest_filter=Report.HostileNamesKeepEveryRow'], { PRIX_REPORT_HOSTILE_OUT: path.join(W, 'hostile') });
// ...and copied elsewhere: the page and its folder travel together
fs.cpSync(path.join(W, 'multi'), path.join(W, 'copied'), { recursive: true });
fs.rmSync(path.join(W, 'multi', 'report_files'), { recursive: true, force: true });
console.log('reports ready in ' + ((Date.now() - t0) / 1000).toFixed(1) + ' s');

async function checkReport(browser, dir, agents, opts) {
  const page = await browser.newPage();
  await page.setViewport({ width: 1400, height: 1000 });
  const problems = [];
  page.on('console', m => { if (m.type() === 'error' || m.type() === 'warning') problems.push('console ' + m.type() + ': ' + m.text()); });
  page.on('pageerror', e => problems.push('page error: ' + e.message));
  page.on('requestfailed', r => problems.push('request failed: ' + r.url()));
  page.on('request', r => { if (!r.url().startsWith('file://') && !r.url().startsWith('data:')) problems.push('network request: ' + r.url()); });
  const tl = Date.now();
  await page.goto('file://' + path.join(dir, 'report.html'), { waitUntil: 'load' });
  const loadMs = Date.now() - tl;
  const name = path.basename(dir);
  const txt = (sel) => page.$eval(sel, e => e.textContent.trim());

  // summary == summary.json, per agent
  for (const [ai, a] of agents.entries()) {
    const s = JSON.parse(fs.readFileSync(path.join(a.evalDir, 'summary.json'), 'utf8'));
    const row = `#summary-grid tr[data-agent="${a.name}"]`;
    eq(await txt(row + ' td[data-k="score"]'), pct(s.score), name + ' ' + a.name + ' summary score');
    for (const m of Object.keys(s.metrics)) eq(await txt(`${row} td[data-k="${m}"]`), pct(s.metrics[m]), name + ' ' + a.name + ' summary ' + m);
    eq(await txt(row + ' td[data-k="valid"]'), String(s.valid_scenes), name + ' valid count');
    a.csv = readCsv(path.join(a.evalDir, 'scenes.csv'));
    a.index = ai;
  }
  const metrics = await page.evaluate(() => window.prixReport.data.metrics);
  const scoreName = await page.evaluate(() => window.prixReport.data.score_name);
  // meta
  for (const k of ['metric', 'scorer version', 'prix', 'date', 'dataset']) ok((await page.$(`dd[data-meta="${k}"]`)) !== null, name + ' meta ' + k);

  // histogram bins == scenes.csv
  for (const a of agents) {
    const bins = new Array(20).fill(0);
    a.csv.forEach(r => { const v = num(r[scoreName]); if (v !== null) bins[Math.min(19, Math.floor(v * 20))]++; });
    const shown = await page.$$eval(`#hist svg[data-agent="${a.name}"] rect`, rs => rs.map(r => +r.getAttribute('data-count')));
    eq(JSON.stringify(shown), JSON.stringify(bins), name + ' ' + a.name + ' histogram');
  }
  // per-kind table == mean over scenes.csv rows of that kind
  for (const a of agents) {
    const by = {};
    a.csv.forEach(r => { if (r.valid !== '1') return; (by[r.name] = by[r.name] || []).push(num(r[scoreName])); });
    for (const k of Object.keys(by)) {
      const mean = by[k].reduce((x, y) => x + y, 0) / by[k].length;
      eq(await txt(`#kind-grid tr[data-kind="${k}"] td[data-agent="${a.name}"]`), pct(mean), name + ' kind ' + k + ' ' + a.name);
    }
  }

  // rendered table rows == scenes.csv (columns by header)
  const heads = await page.$$eval('#thead th', ths => ths.map(t => t.getAttribute('data-col')));
  async function visibleRows() {
    return page.$$eval('#tbody tr.r', trs => trs.map(tr => ({ agent: tr.getAttribute('data-agent'), scene: +tr.getAttribute('data-scene'),
      cells: Array.from(tr.children).map(td => td.textContent) })));
  }
  function checkRows(rows, what) {
    for (const r of rows) {
      const a = agents.find(x => x.name === r.agent), c = a.csv[r.scene];
      const cell = k => r.cells[heads.indexOf(k)];
      eq(cell('token'), c.token, what + ' token');
      eq(cell('score'), fix(num(c[scoreName]), 3), what + ' ' + c.token + ' score');
      for (const m of metrics) eq(cell(m), fix(num(c[m]), m === 'EP' ? 3 : 2), what + ' ' + c.token + ' ' + m);
      eq(cell('pdm'), fix(num(c['pdm_closed_' + scoreName]), 3), what + ' ' + c.token + ' PDM-Closed');
      const reason = cell('reason'), fn = failedNames(c);
      if (c.valid !== '1') ok(reason.startsWith('invalid: '), what + ' invalid reason');
      else if (fn.size === 0) eq(reason, '', what + ' ' + c.token + ' no failure');
      else ok(fn.has(reason.split(':')[0]), what + ' ' + c.token + ' first failure "' + reason + '" is one of ' + [...fn].join(','));
    }
  }
  const first = await visibleRows();
  ok(first.length > 0, name + ' table rendered');
  checkRows(first, name + ' table');
  const total = agents.reduce((s, a) => s + a.csv.length, 0);
  eq(await page.$eval('#count', e => +e.getAttribute('data-rows')), total, name + ' row count');

  // sorting by the score, both ways, n/a last
  await page.click('#thead th[data-col="score"]');
  let rows = await visibleRows();
  const allScores = agents.flatMap(a => a.csv.map(r => num(r[scoreName]))).filter(v => v !== null).sort((x, y) => x - y);
  eq(rows[0].cells[heads.indexOf('score')], fix(allScores[0], 3), name + ' ascending sort: first is the minimum');
  const asc = rows.map(r => r.cells[heads.indexOf('score')]).filter(v => v !== 'n/a').map(Number);
  ok(asc.every((v, k) => k === 0 || asc[k - 1] <= v), name + ' ascending order');
  await page.click('#thead th[data-col="score"]');
  rows = await visibleRows();
  eq(rows[0].cells[heads.indexOf('score')], fix(allScores[allScores.length - 1], 3), name + ' descending sort: first is the maximum');
  checkRows(rows, name + ' sorted table');
  // sorting by a text column
  await page.click('#thead th[data-col="token"]');
  rows = await visibleRows();
  const toks = agents.flatMap(a => a.csv.map(r => r.token)).sort((x, y) => x.localeCompare(y));
  eq(rows[0].cells[heads.indexOf('token')], toks[0], name + ' token sort');
  // scrolled to the end, the last rows are rendered too
  await page.$eval('#table-wrap', w => { w.scrollTop = w.scrollHeight; });
  await new Promise(r => setTimeout(r, 150));
  rows = await visibleRows();
  eq(rows[rows.length - 1].cells[heads.indexOf('token')], toks[toks.length - 1], name + ' virtual table end');
  checkRows(rows, name + ' end of table');

  // filters: agent, failed sub-score, kind
  const setSel = async (id, v) => { await page.select('#' + id, v); };
  const count = () => page.$eval('#count', e => +e.getAttribute('data-rows'));
  for (const a of agents) {
    await setSel('f-agent', String(a.index));
    eq(await count(), a.csv.length, name + ' agent filter ' + a.name);
    for (const m of metrics) {
      await setSel('f-failed', m);
      eq(await count(), a.csv.filter(r => failedNames(r).has(m)).length, name + ' ' + a.name + ' failed ' + m);
      checkRows(await visibleRows(), name + ' failed ' + m);
    }
    await setSel('f-failed', 'none');
    eq(await count(), a.csv.filter(r => r.valid === '1' && failedNames(r).size === 0).length, name + ' ' + a.name + ' passing');
    await setSel('f-failed', '');
  }
  const kinds = [...new Set(agents[0].csv.map(r => r.name))];
  await setSel('f-agent', '0');
  await setSel('f-kind', kinds[0]);
  eq(await count(), agents[0].csv.filter(r => r.name === kinds[0]).length, name + ' kind filter ' + kinds[0]);
  await setSel('f-kind', '');

  // scene view: worst first, cameras, BEV, toggles, keyboard
  await page.click('#thead th[data-col="score"]');  // token -> score ascending
  const top = (await visibleRows())[0];
  await page.click('#tbody tr.r');
  await page.waitForSelector('#view:not([hidden])');
  eq(await txt('#v-token'), agents[0].csv[top.scene].token, name + ' scene view opens the clicked scene');
  const det = await page.evaluate(i => window.prixReport.data.details[i] || null, top.scene);
  ok(det !== null, name + ' the worst scene has pictures');
  if (det && det.cameras && det.cameras.length) {
    await page.waitForFunction(() => Array.from(document.querySelectorAll('#v-cams img')).every(i => i.complete), { timeout: 5000 });
    const sizes = await page.$$eval('#v-cams img', is => is.map(i => i.naturalWidth));
    ok(sizes.length === 3 && sizes.every(w => w > 0), name + ' three camera images load: ' + sizes);
    ok((await page.$$('#v-cams polyline')).length > 0, name + ' trajectories projected into the cameras');
  } else if (opts.cameras) {
    ok(false, name + ' expected camera images');
  }
  ok((await page.$$('#bev-svg polygon')).length > 3, name + ' BEV map drawn');
  for (const a of agents) ok((await page.$$(`#bev-svg [data-traj="${a.name}"]`)).length > 0, name + ' BEV plan of ' + a.name);
  ok((await page.$$('#bev-svg [data-traj="pdm"]')).length === 1, name + ' BEV PDM-Closed');
  // toggle the first agent off and on
  await page.click('#v-toggles input[data-key="a0"]');
  eq((await page.$$(`#v-body [data-traj="${agents[0].name}"]`)).length, 0, name + ' toggle hides ' + agents[0].name);
  await page.click('#v-toggles input[data-key="a0"]');
  ok((await page.$$(`#v-body [data-traj="${agents[0].name}"]`)).length > 0, name + ' toggle shows it again');
  if (opts.failureBox) ok((await page.$$('#bev-svg [data-fail]')).length > 0, name + ' failure drawn in the BEV');
  // a failing scene's reasons in the view equal the table's first reason
  const firstReason = top.cells[heads.indexOf('reason')];
  if (firstReason) ok((await txt('#v-fails')).includes(firstReason.slice(firstReason.indexOf(':') + 2)), name + ' view lists the first failure');
  await page.screenshot({ path: path.join(W, name + '_scene.png') });
  if (args.screenshots && opts.shotName) {
    // the view in full: scroll the overlay is not needed at this size
    await page.screenshot({ path: path.join(args.screenshots, opts.shotName + '_scene.png') });
  }
  // keyboard: next, previous, close
  const before = await txt('#v-token');
  await page.keyboard.press('j');
  const after = await txt('#v-token');
  ok(after !== before, name + ' j moves to the next scene');
  await page.keyboard.press('k');
  eq(await txt('#v-token'), before, name + ' k moves back');
  await page.keyboard.press('Escape');
  ok(await page.$eval('#view', v => v.hidden), name + ' Escape closes the view');
  if (opts.noPictureScene) {
    await setSel('f-agent', '0');
    const i = await page.evaluate(() => { const d = window.prixReport.data; for (let k = 0; k < d.scenes.token.length; k++) if (!d.details[k]) return k; return -1; });
    ok(i >= 0, name + ' some scene has no pictures');
    await page.evaluate(i => { const rows = window.prixReport.rows(); window.prixReport.open(rows.findIndex(r => r.i === i)); }, i);
    ok((await page.$('#v-nopic')) !== null, name + ' a scene without pictures says so');
    await page.keyboard.press('Escape');
  }
  if (opts.charts) {
    ok(!(await page.$eval('#training', e => e.hidden)), name + ' training section shown');
    eq((await page.$$('#charts .chart')).length, opts.charts, name + ' training charts');
    ok((await page.$$('#charts path')).length >= opts.charts, name + ' chart lines');
  }
  await page.$eval('#table-wrap', w => { w.scrollTop = 0; });
  await page.screenshot({ path: path.join(W, name + '_summary.png'), fullPage: true });
  if (args.screenshots && opts.shotName) await page.screenshot({ path: path.join(args.screenshots, opts.shotName + '_summary.png'), fullPage: true });
  eq(problems.join('\n'), '', name + ' console errors, failed or network requests');
  console.log(name + ': loaded in ' + loadMs + ' ms');
  await page.close();
}

// The hostile page renders every row with the names as text, and nothing injected runs: the
// names' payloads set window.__pwned or add <img>/<svg>/<script> elements if they ever become markup.
async function checkHostile(browser, dir) {
  const page = await browser.newPage();
  await page.setViewport({ width: 1400, height: 1000 });
  const problems = [];
  page.on('pageerror', e => problems.push('page error: ' + e.message));
  page.on('console', m => { if (m.type() === 'error') problems.push('console error: ' + m.text()); });
  page.on('request', r => { if (!r.url().startsWith('file://') && !r.url().startsWith('data:')) problems.push('network request: ' + r.url()); });
  await page.goto('file://' + path.join(dir, 'report.html'), { waitUntil: 'load' });
  const html = fs.readFileSync(path.join(dir, 'report.html'), 'utf8');
  const open = '<script id="prix-data" type="application/json">';
  const data = JSON.parse(html.slice(html.indexOf(open) + open.length, html.indexOf('</script>', html.indexOf(open))));
  const tokens = data.scenes.token, names = data.agents.map(a => a.name);
  ok(tokens.length === 10 && names.length === 2, 'hostile: the page data holds 10 tokens and 2 agents');
  ok(await page.evaluate(() => !!(window.prixReport && window.prixReport.data)), 'hostile: the page script ran (page not blanked)');
  eq(await page.evaluate(() => window.__pwned === undefined), true, 'hostile: no injected script ran');
  eq(await page.$$eval('img, svg image, iframe', es => es.length), 0, 'hostile: no injected <img>/<iframe>');
  eq(await page.$$eval('script', ss => ss.length), 2, 'hostile: only the page\'s two <script> elements');
  eq(await page.$eval('#count', e => +e.getAttribute('data-rows')), tokens.length * names.length, 'hostile: row count');
  const shown = await page.$$eval('#tbody tr.r', trs => trs.map(tr => ({ agent: tr.getAttribute('data-agent'), scene: +tr.getAttribute('data-scene') })));
  eq(shown.length, tokens.length * names.length, 'hostile: every row rendered');
  const heads = await page.$$eval('#thead th', ths => ths.map(t => t.getAttribute('data-col')));
  const cells = await page.$$eval('#tbody tr.r', trs => trs.map(tr => Array.from(tr.children).map(td => td.textContent)));
  const shownTokens = cells.map(c => c[heads.indexOf('token')]).sort(), want = tokens.concat(tokens).sort();
  eq(JSON.stringify(shownTokens), JSON.stringify(want), 'hostile: every token shown as text');
  eq(JSON.stringify([...new Set(shown.map(r => r.agent))].sort()), JSON.stringify(names.slice().sort()), 'hostile: both agents\' rows');
  eq(JSON.stringify(await page.$$eval('#summary-grid tr[data-agent]', trs => trs.map(t => t.getAttribute('data-agent')))), JSON.stringify(names),
    'hostile: summary rows name the agents');
  eq(await page.evaluate(() => document.title), data.title, 'hostile: the title is text');
  // the scene view of every row opens and shows its token as text
  for (let k = 0; k < tokens.length; k++) {
    await page.evaluate(i => { window.prixReport.open(window.prixReport.rows().findIndex(r => r.i === i)); }, k);
    eq(await page.$eval('#v-token', e => e.textContent), tokens[k], 'hostile: scene view ' + k + ' token');
    await page.keyboard.press('Escape');
  }
  eq(await page.evaluate(() => window.__pwned === undefined), true, 'hostile: still nothing injected ran after the views');
  eq(problems.join('\n'), '', 'hostile: page errors or network requests');
  console.log('hostile: ' + shown.length + ' rows rendered');
  await page.close();
}

(async () => {
  const browser = await puppeteer.launch({ executablePath: CHROMIUM, headless: true, args: ['--no-sandbox', '--disable-gpu'] });
  try {
    await checkHostile(browser, path.join(W, 'hostile'));
    await checkReport(browser, path.join(W, 'cases'), [{ name: 'case', evalDir: path.join(W, 'cases') }], { failureBox: false });
    await checkReport(browser, path.join(W, 'cases22'), [{ name: 'case', evalDir: path.join(W, 'cases22') }], { failureBox: false });
    await checkReport(browser, path.join(W, 'eval'), [{ name: 'constant-velocity', evalDir: path.join(W, 'eval') }],
      { cameras: true, noPictureScene: true, shotName: 'report_eval' });
    const multi = ['constant-velocity', 'expert', 'pdm-closed'].map(n => ({ name: n, evalDir: path.join(W, 'copied', 'eval', n) }));
    await checkReport(browser, path.join(W, 'copied'), multi, { cameras: true, charts: 2, shotName: 'report_demo' });
    // the page without its images folder still works and says the images are missing
    const page = await browser.newPage();
    const errs = [];
    page.on('pageerror', e => errs.push(e.message));
    await page.goto('file://' + path.join(W, 'multi', 'report.html'));
    await page.evaluate(() => { const d = window.prixReport.data; const k = +Object.keys(d.details)[0]; window.prixReport.open(window.prixReport.rows().findIndex(r => r.i === k)); });
    await page.waitForFunction(() => document.querySelectorAll('#v-cams img').length === 0 && document.querySelector('#v-cams').textContent.includes('image missing'), { timeout: 5000 })
      .then(() => ok(true, ''), () => ok(false, 'missing images are reported on the page'));
    eq(errs.join('\n'), '', 'page without images: no page errors');
    await page.close();
  } finally {
    await browser.close();
  }
  console.log(`report_test: ${checks} checks, ${failures} failed, ${((Date.now() - t0) / 1000).toFixed(1)} s`);
  process.exit(failures ? 1 : 0);
})().catch(e => { console.error(e); process.exit(1); });
