#!/usr/bin/env bash
# Regenerates docs/images/world_<kind>_<weather>.png: one `prix world show` picture per scenario
# kind, cycling through the weathers. Usage: scripts/world_pictures.sh [path/to/prix]
set -euo pipefail
PRIX=${1:-build/prix}
ROOT=$(cd "$(dirname "$0")/.." && pwd)
TMP=$(mktemp -d)
trap 'rm -rf "$TMP"' EXIT
KINDS=(lane_follow car_following stopped_lead turn_left turn_right intersection_straight red_light obstacle pedestrian_crossing)
WEATHERS=(clear rain snow fog night clear rain snow night)
ALL_KINDS="${KINDS[*]}"
mkdir -p "$ROOT/docs/images"
for i in "${!KINDS[@]}"; do
  k=${KINDS[$i]}; w=${WEATHERS[$i]}
  {
    echo "scenarios:"
    for o in $ALL_KINDS; do [ "$o" = "$k" ] && echo "  $o: 1" || echo "  $o: 0"; done
    echo "weather:"
    for o in clear rain snow fog night; do [ "$o" = "$w" ] && echo "  $o: 1" || echo "  $o: 0"; done
  } > "$TMP/$k.yaml"
  "$PRIX" world generate --config "$TMP/$k.yaml" --scenes 1 --seed $((100 + i)) --out "$TMP/$k" --no-progress
  "$PRIX" world show "$TMP/$k" --scene 0 --out "$ROOT/docs/images/world_${k}_${w}.png"
done
