#!/usr/bin/env bash
# Does the camera planner use the ego speed, and does it refine its anchors? After a `prix demo`
# run, for every test scene of the given kinds:
#  1. plans prix-tiny and the ego-status MLP on the scene's own three images with the scene's
#     status but the speed replaced by each of SPEEDS (one `prix plan --images ... --status ...` with
#     every speed's status, planned as one batch), and
#     reports how far the 4 s point moves forward between the slowest and the fastest status
#     (a planner that reads the speed moves it by tens of metres; one that ignores it, by ~0);
#  2. plans the scene as scored (`prix plan --data --scene`) and reports the mean distance (ADE
#     over the 8 poses) from prix-tiny's plan to its nearest anchor, against the expert's future
#     to its nearest anchor (a plan much closer to an anchor than the expert is: the regression
#     barely refines the chosen mode).
# Usage: bench/status_probe.sh [DEMO_DIR] [BUILD_DIR] [KINDS] [SPEEDS]
#        (default runs/demo, build, "turn_left,turn_right,lane_follow", "1 4 7 10"; three `prix plan`
#        runs per scene, ~90 such scenes in the default demo)
set -euo pipefail
cd "$(dirname "$0")/.."
DEMO=${1:-runs/demo}; BUILD=${2:-build}; KINDS=${3:-turn_left,turn_right,lane_follow}; SPEEDS=${4:-1 4 7 10}
PRIX="$BUILD/prix"
W="$DEMO/world"; CK="$DEMO/runs/prix-tiny/checkpoints/final.safetensors"; MLP="$DEMO/runs/ego-status-mlp/checkpoints/final.safetensors"
[ -f "$W/manifest.json" ] && [ -f "$CK" ] && [ -f "$MLP" ] && [ -f "$DEMO/anchors.safetensors" ] ||
  { echo "status_probe: run prix demo into $DEMO first" >&2; exit 1; }
OUT="$DEMO/status_probe"; rm -rf "$OUT"; mkdir -p "$OUT"
python3 - "$PRIX" "$W" "$CK" "$MLP" "$DEMO/anchors.safetensors" "$KINDS" "$SPEEDS" "$OUT" <<'PY'
import array, collections, json, math, struct, subprocess, sys
prix, world, ck, mlp, anchors_path, kinds, speeds, out = sys.argv[1:]
kinds, speeds = kinds.split(","), [float(v) for v in speeds.split()]

def plan(args, path):
    subprocess.run([prix, "plan", "--out", path, "--threads", "2"] + args, check=True, capture_output=True)
    j = json.load(open(path))
    xy = lambda poses: [(p["x"], p["y"]) for p in poses]
    return [xy(e["poses"]) for e in j["plans"]] if "plans" in j else xy(j["poses"])

def anchors():
    b = open(anchors_path, "rb").read(); n = struct.unpack("<Q", b[:8])[0]; h = json.loads(b[8:8 + n])
    s, e = h["plan_anchor"]["data_offsets"]; a = array.array("f", b[8 + n + s:8 + n + e]); K, T, _ = h["plan_anchor"]["shape"]
    return [[(a[(k * T + t) * 2], a[(k * T + t) * 2 + 1]) for t in range(T)] for k in range(K)]

def ade(p, q): return sum(math.hypot(a[0] - b[0], a[1] - b[1]) for a, b in zip(p, q)) / len(p)

A = anchors()
stats = collections.defaultdict(lambda: collections.defaultdict(list))
tokens = open(f"{world}/splits/test.txt").read().split()
for i, tok in enumerate(tokens):
    sc = json.load(open(f"{world}/scenes/{tok}/scene.json"))
    if sc["scenario"] not in kinds: continue
    c = sc["current_index"]; ego = sc["ego"]; x0, y0, h0 = ego[c]["pose"]
    fut = []
    for f in ego[c + 1:c + 9]:
        dx, dy = f["pose"][0] - x0, f["pose"][1] - y0
        fut.append((math.cos(h0) * dx + math.sin(h0) * dy, -math.sin(h0) * dx + math.cos(h0) * dy))
    cams = [f"{world}/scenes/{tok}/{n}.jpg" for n in ("cam_l0", "cam_f0", "cam_r0")]
    ax, ay = ego[c]["a"]
    for name, weights in (("prix-tiny", ck), ("ego-status-mlp", mlp)):
        plans = plan(["--checkpoint", weights, "--images", *cams, "--status"] + [f"{sc['command']} {v} 0 {ax} {ay}" for v in speeds],
                     f"{out}/p.json")
        far = [p[-1][0] for p in (plans if len(speeds) > 1 else [plans])]
        stats[sc["scenario"]][name + " speed"].append(far[-1] - far[0])
    p = plan(["--checkpoint", ck, "--data", "world:" + world, "--scene", tok], f"{out}/p.json")
    stats[sc["scenario"]]["plan->anchor"].append(min(ade(p, a) for a in A))
    stats[sc["scenario"]]["expert->anchor"].append(min(ade(fut, a) for a in A))
    stats[sc["scenario"]]["plan->expert"].append(ade(p, fut))
    print(f"\rstatus_probe: scene {i + 1}/{len(tokens)}", end="", file=sys.stderr, flush=True)
print(file=sys.stderr)
m = lambda v: sum(v) / len(v)
print(f"| kind | scenes | 4 s point moved forward, speed {speeds[0]:g} -> {speeds[-1]:g} m/s: prix-tiny | ego-status MLP "
      "| ADE plan -> nearest anchor | expert -> nearest anchor | plan -> expert |")
print("|---|---|---|---|---|---|---|")
for k, s in sorted(stats.items()):
    print(f"| {k} | {len(s['plan->anchor'])} | {m(s['prix-tiny speed']):.1f} m | {m(s['ego-status-mlp speed']):.1f} m "
          f"| {m(s['plan->anchor']):.2f} m | {m(s['expert->anchor']):.2f} m | {m(s['plan->expert']):.2f} m |")
PY
rm -f "$OUT/p.json"
