#!/usr/bin/env bash
# Benchmarks every model preset with `prix bench` and writes docs/benchmarks.md (a table like the
# paper's: parameters, GFLOPs, latency, FPS), naming the machine. Also measures the training-step
# throughput of prix-tiny and prix, and the peak resident memory of `prix plan`.
# Usage: bench/run_all.sh [BUILD_DIR] [THREADS] [ITERS]
set -euo pipefail
cd "$(dirname "$0")/.."
BUILD=${1:-build}; THREADS=${2:-2}; ITERS=${3:-10}
PRIX="$BUILD/prix"
OUT=docs/benchmarks.md
TMP=$(mktemp -d)
trap 'rm -rf "$TMP"' EXIT
cpu=$(lscpu | sed -n 's/^Model name: *//p' | head -1)
presets="prix prix-sa256 prix-sa768 prix-separate prix-nocart prix-r50 prix-mlp prix-transformer prix-lstm prix-tiny ego-status-mlp"
{
  echo "# Benchmarks"
  echo
  echo "Measured by \`bench/run_all.sh\` on $(date -u +%Y-%m-%d): $cpu, $(nproc) cores, $THREADS threads, LibTorch $(dpkg-query -W -f='${Version}' libtorch-dev 2>/dev/null || echo '?') (CPU, OpenBLAS + oneDNN), float32, batch 1."
  echo "Timed: tensors in -> trajectory out after warm-up, camera preprocessing excluded, optimised runtime (BN folded, value projection cached, last DDIM update skipped, auxiliary heads off; \`prix bench --faithful\` times the plain model)."
  echo
  echo "| preset | parameters | GFLOPs/frame | latency min (ms) | p50 (ms) | p90 (ms) | FPS | GFLOP/s | % of matmul peak |"
  echo "|---|---|---|---|---|---|---|---|---|"
} > "$TMP/md"
for p in $presets; do
  "$PRIX" bench --model "$p" --threads "$THREADS" --iters "$ITERS" --warmup 2 --json > "$TMP/$p.json"
  python3 - "$TMP/$p.json" "$p" >> "$TMP/md" <<'PY'
import json, sys
j = json.load(open(sys.argv[1]))
print(f"| {sys.argv[2]} | {j['params']:,} | {j['gflops']:.2f} | {j['latency_ms']['min']:.1f} | {j['latency_ms']['p50']:.1f} | "
      f"{j['latency_ms']['p90']:.1f} | {j['fps']:.2f} | {j['achieved_gflops_per_s']:.1f} | {100*j['fraction_of_peak']:.0f}% |")
PY
done
peak=$(python3 -c "import json;print(round(json.load(open('$TMP/prix.json'))['peak_matmul_gflops_per_s'],1))")
"$PRIX" bench --model prix --threads "$THREADS" --iters "$ITERS" --warmup 2 --faithful --json > "$TMP/faithful.json"
{
  echo
  echo "Matrix-product peak (2048x2048 float32 \`torch::mm\`, $THREADS threads): $peak GFLOP/s. It is OpenBLAS's sgemm; the convolutions run through oneDNN, whose kernels can be faster, so a model above 100% means oneDNN beat that reference, not an error in the count."
  python3 - "$TMP/faithful.json" "$TMP/prix.json" <<'PY'
import json, sys
f = json.load(open(sys.argv[1])); o = json.load(open(sys.argv[2]))
print(f"\n`prix`, faithful eval-mode model vs optimised runtime: p50 {f['latency_ms']['p50']:.1f} ms -> {o['latency_ms']['p50']:.1f} ms "
      f"(min {f['latency_ms']['min']:.1f} -> {o['latency_ms']['min']:.1f}), {f['gflops']:.2f} -> {o['gflops']:.2f} GFLOPs per frame.")
PY
  echo
  echo "## Training steps (forward + losses + backward + AdamW, random in-memory batches)"
  echo
  echo "| model | batch | step p50 (ms) | samples/s |"
  echo "|---|---|---|---|"
} >> "$TMP/md"
for mb in "prix-tiny 8" "prix 1" "prix 8"; do
  set -- $mb
  "$PRIX" bench --train --model "$1" --batch "$2" --threads "$THREADS" --iters 3 --warmup 1 --json > "$TMP/train.json"
  python3 - "$TMP/train.json" >> "$TMP/md" <<'PY'
import json, sys
j = json.load(open(sys.argv[1]))
print(f"| {j['model']} | {j['batch']} | {j['step_ms']['p50']:.0f} | {j['samples_per_s']:.2f} |")
PY
done
# Peak resident memory of one `prix plan` call on a generated scene with fresh prix weights.
"$PRIX" world generate --no-progress --config configs/world/default.yaml --scenes 1 --seed 1 --out "$TMP/world" >/dev/null 2>&1
"$PRIX" weights init --model prix --out "$TMP/w.safetensors" >/dev/null
scene=$(ls -d "$TMP"/world/scenes/* | head -1)
/usr/bin/time -v "$PRIX" plan --checkpoint "$TMP/w.safetensors" --images "$scene/cam_l0.jpg" "$scene/cam_f0.jpg" "$scene/cam_r0.jpg" \
  --status "1 8 0 0 0" --out "$TMP/traj.json" --threads "$THREADS" 2> "$TMP/time.txt" >/dev/null
rss=$(sed -n 's/.*Maximum resident set size (kbytes): //p' "$TMP/time.txt")
{
  echo
  echo "## Memory"
  echo
  echo "Peak resident memory of \`prix plan\` (model \`prix\`, one frame, load + plan + write): $((rss / 1024)) MiB."
} >> "$TMP/md"
mv "$TMP/md" "$OUT"
echo "wrote $OUT"
