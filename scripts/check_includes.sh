#!/usr/bin/env bash
# The include rule (docs/design.md, "Areas and the include rule"): an area includes only areas
# below it. Run by the build (target include_rule, part of ALL): an include that climbs fails it,
# naming the file and the edge. The edges still climbing, listed in KNOWN below, are the debt
# docs/design.md names (each is to be removed, none may be added).
set -euo pipefail
cd "$(dirname "$0")/.."
declare -A RANK=([core]=0 [io]=1 [torchutil]=1 [geom]=1 [scene]=2 [world]=3 [data]=3 [model]=4 [train]=5
                 [eval]=6 [viz]=6 [infer]=7 [report]=8)
KNOWN=" "
bad=0
while IFS= read -r f; do
  rel=${f#src/}; rel=${rel#include/prix/}
  area=${rel%%/*}
  [ -n "${RANK[$area]:-}" ] || continue
  while IFS= read -r inc; do
    to=${inc#prix/}; to=${to%%/*}
    [ "$to" = "$area" ] && continue
    if [ -z "${RANK[$to]:-}" ]; then
      echo "include rule: $f includes prix/$to/..., an area not in scripts/check_includes.sh" >&2; bad=1; continue
    fi
    if (( RANK[$to] > RANK[$area] )) && [[ "$KNOWN" != *" $area->$to "* ]]; then
      echo "include rule: $f: $area includes ${inc} (area $to is above $area; docs/design.md)" >&2; bad=1
    fi
  done < <(grep -ho '#include "prix/[a-z_]*/[^"]*"' "$f" | sed 's/#include "//; s/"$//' | sort -u)
done < <(find src include/prix -name '*.h' -o -name '*.cpp' | sort)
exit $bad
