#!/usr/bin/env python3
"""The ablation study's table and bar chart (bench/ablations.sh step 5).

Reads OUT/eval/<row>.s<seed>/summary.json (prix eval, PDMS on the curated world's test split),
writes mean +- sample std over seeds of PDMS and its sub-scores per row, next to the paper's
NAVSIM navtest number where our sources give one, and a bar chart (SVG rendered to PNG by headless
chromium). The result replaces what lies between the results markers of DOC; the rest of DOC
(the discussion) is kept. Standard library only.
"""
import argparse
import json
import math
import os
import shutil
import subprocess
import sys
import tempfile

BEGIN, END = "<!-- ablations:results:begin -->", "<!-- ablations:results:end -->"
SUBS = ["NC", "DAC", "DDC", "TTC", "EP", "C"]
LABELS = {
    "full": "full prix-tiny (shared CaRT, diffusion, 20 anchors, 2 steps)",
    "no-cart": "no CaRT",
    "separate-cart": "separate CaRT per stage",
    "no-agent-loss": "without the agent loss",
    "no-bev-loss": "without the BEV semantic loss",
    "no-aux-losses": "without both auxiliary losses",
    "mlp-head": "MLP planner head",
    "transformer-head": "Transformer planner head",
    "lstm-head": "LSTM planner head",
    "steps-1": "1 denoising step",
    "steps-4": "4 denoising steps",
    "anchors-10": "10 anchors",
    "anchors-40": "40 anchors",
}
CHART_LABELS = dict(LABELS, full="full prix-tiny")
# The paper's NAVSIM navtest PDMS for the same rows, where our sources have it
# (shared/spec/prix-model.md §5.4 quotes the planner-head rows; the headline 87.8 is the
# full model). The other rows' numbers are in the paper's ablation tables, which the sources
# we can read here do not reproduce; they stay empty rather than guessed.
PAPER = {"full": 87.8, "mlp-head": 85.1, "transformer-head": 85.4, "lstm-head": 86.7}


def mean_std(xs):
    m = sum(xs) / len(xs)
    s = math.sqrt(sum((x - m) ** 2 for x in xs) / (len(xs) - 1)) if len(xs) > 1 else 0.0
    return m, s


def svg_chart(rows, stats, full_mean):
    bar_h, gap, left, right, top = 22, 8, 300, 80, 40
    width = 900
    height = top + len(rows) * (bar_h + gap) + 40
    lo = 0.0
    hi = max(100.0, max(stats[r]["PDMS"][0] + stats[r]["PDMS"][1] for r in rows))
    x = lambda v: left + (width - left - right) * (v - lo) / (hi - lo)
    out = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{width}" height="{height}" font-family="DejaVu Sans, sans-serif" font-size="13">',
           f'<rect width="{width}" height="{height}" fill="white"/>',
           f'<text x="{left}" y="22" font-size="15" font-weight="bold">PDMS on the curated world\'s test split (mean &#177; std over seeds)</text>']
    for v in range(0, 101, 20):
        out.append(f'<line x1="{x(v):.1f}" y1="{top - 6}" x2="{x(v):.1f}" y2="{height - 30}" stroke="#ddd"/>')
        out.append(f'<text x="{x(v):.1f}" y="{height - 14}" text-anchor="middle" fill="#555">{v}</text>')
    for i, r in enumerate(rows):
        y = top + i * (bar_h + gap)
        m, s = stats[r]["PDMS"]
        color = "#3b6ea8" if r == "full" else ("#7a9cc6" if m >= full_mean else "#c97b63")
        out.append(f'<text x="{left - 8}" y="{y + bar_h * 0.7:.1f}" text-anchor="end">{CHART_LABELS.get(r, r)}</text>')
        out.append(f'<rect x="{x(0):.1f}" y="{y}" width="{x(m) - x(0):.1f}" height="{bar_h}" fill="{color}"/>')
        out.append(f'<line x1="{x(max(lo, m - s)):.1f}" y1="{y + bar_h / 2}" x2="{x(m + s):.1f}" y2="{y + bar_h / 2}" stroke="black" stroke-width="1.5"/>')
        for e in (max(lo, m - s), m + s):
            out.append(f'<line x1="{x(e):.1f}" y1="{y + 5}" x2="{x(e):.1f}" y2="{y + bar_h - 5}" stroke="black" stroke-width="1.5"/>')
        out.append(f'<text x="{x(m + s) + 6:.1f}" y="{y + bar_h * 0.7:.1f}">{m:.1f}</text>')
    out.append(f'<line x1="{x(full_mean):.1f}" y1="{top - 6}" x2="{x(full_mean):.1f}" y2="{height - 30}" stroke="#3b6ea8" stroke-dasharray="4 3"/>')
    out.append("</svg>")
    return "\n".join(out), width, height


def render_png(svg, width, height, png):
    chromium = shutil.which("chromium") or shutil.which("chromium-browser")
    if not chromium:
        print("ablations_report: no chromium, the chart stays an SVG", file=sys.stderr)
        return False
    with tempfile.TemporaryDirectory() as d:
        html = os.path.join(d, "chart.html")
        with open(html, "w") as f:
            f.write(f'<html><body style="margin:0">{svg}</body></html>')
        shot = os.path.join(d, "chart.png")
        subprocess.run([chromium, "--headless", "--no-sandbox", "--disable-gpu", "--hide-scrollbars",
                        f"--window-size={width},{height}", f"--screenshot={shot}", "file://" + html],
                       check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, timeout=120)
        os.makedirs(os.path.dirname(png) or ".", exist_ok=True)
        shutil.move(shot, png + ".tmp")
        os.replace(png + ".tmp", png)
    return True


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", required=True)
    ap.add_argument("--doc", required=True)
    ap.add_argument("--chart", required=True)
    ap.add_argument("--rows", required=True)
    ap.add_argument("--seeds", required=True)
    ap.add_argument("--epochs", required=True)
    ap.add_argument("--procs", default="1")
    ap.add_argument("--wall", type=int, default=0)
    ap.add_argument("--world", required=True)
    a = ap.parse_args()
    rows, seeds = a.rows.split(), a.seeds.split()
    stats, train_s = {}, {}
    for r in rows:
        per = {k: [] for k in ["PDMS"] + SUBS}
        secs = []
        for s in seeds:
            p = os.path.join(a.out, "eval", f"{r}.s{s}", "summary.json")
            if not os.path.exists(p):
                sys.exit(f"ablations_report: {p} is missing (run bench/ablations.sh to the end)")
            j = json.load(open(p))
            per["PDMS"].append(j["PDMS_100"])
            for k in SUBS:
                per[k].append(100 * j["metrics"][k])
            t = os.path.join(a.out, "runs", f"{r}.s{s}", "train_seconds")
            if os.path.exists(t):
                secs.append(int(open(t).read()))
        stats[r] = {k: mean_std(v) for k, v in per.items()}
        stats[r]["raw"] = per["PDMS"]
        train_s[r] = sum(secs) / len(secs) if secs else None
    manifest = json.load(open(os.path.join(a.world, "manifest.json")))
    full = stats["full"]["PDMS"][0] if "full" in stats else None
    lines = [BEGIN, "",
             f"Measured by `bench/ablations.sh`: world of {manifest['scenes']} curated scenes (seed {manifest['seed']}: "
             f"{manifest['splits']['train']} train / {manifest['splits']['test']} test), {a.epochs} epochs per training "
             f"({a.procs} data-parallel process(es), global batch 8), "
             f"seeds {', '.join(seeds)}; PDMS (NAVSIM v1.1 rules, 0-100) on the test split, mean &#177; sample std over the "
             f"seeds; the whole study took {a.wall // 60} min on this 2-core machine.", "",
             "| row | PDMS | per seed | NC | DAC | DDC | TTC | EP | C | &#916; vs full | train s | paper (NAVSIM navtest PDMS) |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        st = stats[r]
        m, s = st["PDMS"]
        subs = " | ".join(f"{st[k][0]:.1f}" for k in SUBS)
        delta = "" if r == "full" or full is None else f"{m - full:+.1f}"
        paper = PAPER.get(r)
        paper_s = f"{paper:.1f}" if paper is not None else "not in our sources"
        ts = f"{train_s[r]:.0f}" if train_s[r] is not None else "(inference only)"
        per_seed = " / ".join(f"{v:.1f}" for v in st["raw"])
        lines.append(f"| {LABELS.get(r, r)} | **{m:.1f} &#177; {s:.1f}** | {per_seed} | {subs} | {delta} | {ts} | {paper_s} |")
    lines += ["", f"![PDMS per ablation row]({os.path.relpath(a.chart, os.path.dirname(a.doc))})", "", END]
    block = "\n".join(lines)
    svg, w, h = svg_chart(rows, stats, full if full is not None else 0.0)
    if not render_png(svg, w, h, a.chart):
        with open(os.path.splitext(a.chart)[0] + ".svg", "w") as f:
            f.write(svg)
    doc = open(a.doc).read() if os.path.exists(a.doc) else f"# Ablations\n\n{BEGIN}\n{END}\n"
    if BEGIN not in doc or END not in doc:
        doc += f"\n{BEGIN}\n{END}\n"
    head, rest = doc.split(BEGIN, 1)
    tail = rest.split(END, 1)[1]
    tmp = a.doc + ".tmp"
    with open(tmp, "w") as f:
        f.write(head + block + tail)
    os.replace(tmp, a.doc)
    print(block)


if __name__ == "__main__":
    main()
