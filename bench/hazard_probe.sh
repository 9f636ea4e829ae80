#!/usr/bin/env bash
# Does the camera planner see the hazard? After a `prix demo` run, re-renders the demo's curated
# world with the hazard taken out of the images (`prix world generate --hide-hazards`: same
# scenes, tokens, map, agents and expert; only the pictures lack the stopped queue, the red-light
# queue and red lights, the crossing pedestrians), plans both test splits with the demo's trained
# prix-tiny and compares PDMS per scenario kind, and how much the plans differ.
# A planner that relies on seeing the hazard scores lower (and plans differently) without it.
# The closed-loop part at the end drives the same scenes with `prix drive --hide-hazards`.
# Usage: bench/hazard_probe.sh [DEMO_DIR] [BUILD_DIR]    (default runs/demo, build)
set -euo pipefail
cd "$(dirname "$0")/.."
DEMO=${1:-runs/demo}; BUILD=${2:-build}
PRIX="$BUILD/prix"
W="$DEMO/world"; H="$DEMO/world-hidden"; CK="$DEMO/runs/prix-tiny/checkpoints/final.safetensors"
[ -f "$W/manifest.json" ] && [ -f "$CK" ] || { echo "hazard_probe: run prix demo into $DEMO first" >&2; exit 1; }
seed=$(python3 -c "import json,sys; print(json.load(open(sys.argv[1]))['seed'])" "$W/manifest.json")
scenes=$(python3 -c "import json,sys; print(json.load(open(sys.argv[1]))['scenes'])" "$W/manifest.json")
python3 -c "import json,sys; print(json.load(open(sys.argv[1]))['config_yaml'], end='')" "$W/manifest.json" > "$DEMO/world-config.yaml"
mkdir -p "$H"
cp "$W/curation.json" "$H/curation.json"   # same judged plan: the candidates are not scored again
"$PRIX" world generate --config "$DEMO/world-config.yaml" --scenes "$scenes" --seed "$seed" --threads 2 --no-progress \
  --hide-hazards --out "$H"
for w in world world-hidden; do
  "$PRIX" eval --data "$DEMO/$w" --split test --agent "checkpoint:$CK" --threads 2 --no-progress --worst 0 \
    --out "$DEMO/probe/$w" > /dev/null
done
python3 - "$DEMO/probe" <<'PY'
import csv, collections, sys
d = sys.argv[1]
rows = {w: {r["token"]: r for r in csv.DictReader(open(f"{d}/{w}/scenes.csv"))} for w in ("world", "world-hidden")}
by = collections.defaultdict(lambda: [0, 0.0, 0.0, 0])
for t, r in rows["world"].items():
    h = rows["world-hidden"][t]
    k = by[r["name"]]
    k[0] += 1; k[1] += float(r["PDMS"]); k[2] += float(h["PDMS"]); k[3] += r["PDMS"] != h["PDMS"]
print("| kind | scenes | PDMS, hazard visible | PDMS, hazard hidden | scenes whose score changed |")
print("|---|---|---|---|---|")
for kind, (n, a, b, c) in sorted(by.items()):
    print(f"| {kind} | {n} | {100*a/n:.1f} | {100*b/n:.1f} | {c} |")
PY

# Closed loop: the same rollouts (the demo's first 120 test scenes, 15 s each) driven with the
# hazards visible and hidden from the cameras only (`prix drive --hide-hazards`; the world keeps
# them): how much of the driving the cameras carry.
CL_SCENES=${CL_SCENES:-120}
for mode in visible hidden; do
  flag=""; [ "$mode" = hidden ] && flag="--hide-hazards"
  rm -rf "$DEMO/probe/drive-$mode"
  "$PRIX" drive --data "$DEMO/world" --split test --agent "checkpoint:$CK" --scenes "$CL_SCENES" --threads 2 --no-progress \
    --replays 0 $flag --out "$DEMO/probe/drive-$mode" > /dev/null
done
python3 - "$DEMO/probe" <<'PY'
import csv, collections, sys
d = sys.argv[1]
rows = {m: {r["token"]: r for r in csv.DictReader(open(f"{d}/drive-{m}/routes.csv"))} for m in ("visible", "hidden")}
by = collections.defaultdict(lambda: [0, 0.0, 0.0, 0.0, 0.0])
for t, r in rows["visible"].items():
    h = rows["hidden"][t]
    k = by[r["scenario"]]
    k[0] += 1; k[1] += float(r["cls"]); k[2] += float(h["cls"]); k[3] += float(r["driving_score"]); k[4] += float(h["driving_score"])
print("\nclosed loop, prix-tiny (CLS-R / Driving Score):")
print("| kind | scenes | hazard visible | hazard hidden |")
print("|---|---|---|---|")
tot = [0, 0.0, 0.0, 0.0, 0.0]
for kind, v in sorted(by.items()):
    n = v[0]
    print(f"| {kind} | {n} | {v[1]/n:.1f} / {v[3]/n:.1f} | {v[2]/n:.1f} / {v[4]/n:.1f} |")
    tot = [a + b for a, b in zip(tot, v)]
n = tot[0]
print(f"| all | {n} | {tot[1]/n:.1f} / {tot[3]/n:.1f} | {tot[2]/n:.1f} / {tot[4]/n:.1f} |")
PY
