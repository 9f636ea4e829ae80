#!/usr/bin/env bash
# prix drive's speed: replanning steps per second (rendering, the agent, tracking, traffic and
# scoring included) for an agent on a world split, and how the cost grows with the duration and
# with the number of scenes (it should be linear in both). After `prix demo` (its world and
# prix-tiny); figures in docs/closed-loop.md, "Speed".
# Usage: bench/drive_bench.sh [DEMO_DIR] [BUILD_DIR] [AGENT]   (default runs/demo, build, the demo's prix-tiny)
set -euo pipefail
cd "$(dirname "$0")/.."
DEMO=${1:-runs/demo}; BUILD=${2:-build}
AGENT=${3:-checkpoint:$DEMO/runs/prix-tiny/checkpoints/final.safetensors}
PRIX="$BUILD/prix"
[ -f "$DEMO/world/manifest.json" ] || { echo "drive_bench: run prix demo into $DEMO first" >&2; exit 1; }
out="$DEMO/drive-bench"
run() {  # scenes duration
  rm -rf "$out"
  local t0 t1
  t0=$(date +%s.%N)
  "$PRIX" drive --data "$DEMO/world" --split test --agent "$AGENT" --scenes "$1" --duration-s "$2" --threads 2 \
    --no-progress --replays 0 --out "$out" > /dev/null
  t1=$(date +%s.%N)
  python3 -c "import sys; s,d,a,b=int(sys.argv[1]),float(sys.argv[2]),float(sys.argv[3]),float(sys.argv[4]); r=s*d*2; print(f'| {s} | {d:.0f} | {r:.0f} | {b-a:.1f} | {r/(b-a):.1f} |')" "$1" "$2" "$t0" "$t1"
}
echo "| scenes | duration s | replans | wall s | replans/s |"
echo "|---|---|---|---|---|"
for d in 5 10 15; do run 20 "$d"; done
for s in 10 40; do run "$s" 15; done
