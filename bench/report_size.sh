#!/usr/bin/env bash
# report.html at navtest's size: 12,000 scenes x 4 agents (rows synthesized around a small
# generated world, 50 picture scenes), then the page in headless chromium: size, load, sort,
# filter and scene-view times. Needs a build (test_report) and scripts/setup.sh's chromium/node.
set -euo pipefail
cd "$(dirname "$0")/.."
BUILD=${BUILD:-build}
OUT=${1:-/tmp/prix-report-12k}
rm -rf "$OUT"
PRIX_REPORT_BIG_OUT="$OUT" "$BUILD/test_report" --gtest_filter=Report.TwelveThousandScenesStaySmall | grep -E "12,000|OK|FAILED"
echo "page: $(du -b "$OUT/report.html" | cut -f1) bytes, images folder: $(du -sb "$OUT/report_files" | cut -f1) bytes ($(ls "$OUT/report_files" | wc -l) files)"
node bench/report_load.js "$OUT/report.html"
