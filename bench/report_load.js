#!/usr/bin/env node
// Times a report.html in headless chromium: load, sort (score, token), a filter, a scene view.
'use strict';
const path = require('path');
const puppeteer = require(path.join(__dirname, '..', 'tests', 'browser', 'node_modules', 'puppeteer-core'));
(async () => {
  const file = path.resolve(process.argv[2]);
  const b = await puppeteer.launch({ executablePath: process.env.PRIX_CHROMIUM || '/usr/bin/chromium', headless: true, args: ['--no-sandbox', '--disable-gpu'] });
  const p = await b.newPage();
  await p.setViewport({ width: 1400, height: 1000 });
  const errors = [];
  p.on('pageerror', e => errors.push(e.message));
  let t = Date.now();
  await p.goto('file://' + file, { waitUntil: 'load' });
  await p.waitForSelector('#tbody tr.r');
  const load = Date.now() - t;
  const rows = await p.$eval('#count', e => +e.getAttribute('data-rows'));
  const timed = async (what, fn) => { const t0 = Date.now(); await fn(); await p.evaluate(() => new Promise(r => requestAnimationFrame(() => r()))); return [what, Date.now() - t0]; };
  const res = [['load + first table', load]];
  res.push(await timed('sort by score', () => p.click('#thead th[data-col="score"]')));
  res.push(await timed('sort by token', () => p.click('#thead th[data-col="token"]')));
  res.push(await timed('filter NC failed', () => p.select('#f-failed', 'NC')));
  res.push(await timed('scroll to the end', () => p.$eval('#table-wrap', w => { w.scrollTop = w.scrollHeight; })));
  await p.select('#f-failed', '');
  await p.click('#thead th[data-col="score"]');
  res.push(await timed('open the worst scene', async () => { await p.click('#tbody tr.r'); await p.waitForSelector('#bev-svg'); }));
  const heap = await p.evaluate(() => (performance.memory ? performance.memory.usedJSHeapSize : 0));
  console.log(rows + ' table rows; ' + res.map(([k, v]) => k + ' ' + v + ' ms').join(', ') + '; JS heap ' + (heap / 1e6).toFixed(0) + ' MB' + (errors.length ? '; ERRORS: ' + errors.join(' | ') : ''));
  await b.close();
  process.exit(errors.length ? 1 : 0);
})();
