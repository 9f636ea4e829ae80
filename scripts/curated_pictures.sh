#!/usr/bin/env bash
# Pictures of what curation keeps: the first N test-split scenes (in split order) of each scenario
# kind of a curated dataset, as docs/images/curated/<kind>_<i>.jpg (`prix world show`: stitched
# cameras above the BEV). Usage: scripts/curated_pictures.sh [DATASET [N [path/to/prix]]]
# DATASET defaults to the demo's world (runs/demo/world, `prix demo` with its defaults).
set -euo pipefail
ROOT=$(cd "$(dirname "$0")/.." && pwd)
DATA=${1:-$ROOT/runs/demo/world}
N=${2:-2}
PRIX=${3:-$ROOT/build/prix}
[ -f "$DATA/manifest.json" ] || { echo "curated_pictures: $DATA is not a world dataset (no manifest.json)" >&2; exit 1; }
grep -q '"curation"' "$DATA/manifest.json" || { echo "curated_pictures: $DATA was not curated" >&2; exit 1; }
OUT=$ROOT/docs/images/curated
mkdir -p "$OUT"
declare -A count
while read -r tok; do
  [ -n "$tok" ] || continue
  kind=$(grep -o '"scenario": *"[a-z_]*"' "$DATA/scenes/$tok/scene.json" | head -1 | sed 's/.*"\([a-z_]*\)"$/\1/')
  c=${count[$kind]:-0}
  [ "$c" -lt "$N" ] || continue
  count[$kind]=$((c + 1))
  "$PRIX" world show "$DATA" --scene "$tok" --out "$OUT/${kind}_$((c + 1)).jpg"
  echo "$kind $((c + 1)): $tok"
done < "$DATA/splits/test.txt"
