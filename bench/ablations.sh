#!/usr/bin/env bash
# The paper's ablations at prix-tiny scale on one curated world (issue 15): trains and scores
# every row over several seeds, then writes the table and the bar chart into docs/ablations.md
# (between its results markers; the rest of the file, the paper's numbers and the discussion, is
# kept) and docs/images/ablations.png.
#
# Rows (prix-tiny with one change each; the recipe is configs/train/tiny.yaml with fewer epochs):
#   full             prix-tiny as shipped: shared CaRT, diffusion head (camera sampling), 20 k-means anchors, 2 steps
#   no-cart          cart_mode none (avgpool + upsample residual, no transformer)
#   separate-cart    cart_mode separate (one CaRT per stage at the stage's width)
#   no-agent-loss    agent_class_weight = agent_box_weight = 0
#   no-bev-loss      bev_semantic_weight = 0
#   no-aux-losses    both
#   mlp-head / transformer-head / lstm-head   planner: mlp / transformer / lstm
#   steps-1 / steps-4   the full model's checkpoints, 1 / 4 denoising steps at inference (no training)
#   anchors-10 / anchors-40   num_anchors and k-means k 10 / 40
#
# Sizing (2-core box): the demo's world (1000 curated scenes, seed 0: ~790 train / ~105 test),
# 4 epochs per training on 2 single-thread processes x batch 4 (the recipe's global batch of 8;
# ~35 samples/s for prix-tiny, as the demo trains), 3 seeds: 33 trainings of ~1.7 min, about 1 h
# in all. Resumable: a row/seed whose score exists is not redone.
#
# Usage: bench/ablations.sh [OUT] [BUILD]     (default runs/ablations, build)
#   ABL_SEEDS="0 1 2"  ABL_EPOCHS=4  ABL_SCENES=1000  ABL_WORLD_SEED=0  ABL_ROWS="full no-cart ..."
#   ABL_MAX_STEPS=0 (steps per epoch; >0 only for a smoke run)  ABL_DOC=docs/ablations.md
#   ABL_PROCS=2 (data-parallel processes per training, `prix train --procs`; the batch is split)
set -euo pipefail
cd "$(dirname "$0")/.."
OUT=${1:-runs/ablations}; BUILD=${2:-build}
SEEDS=${ABL_SEEDS:-0 1 2}; EPOCHS=${ABL_EPOCHS:-4}; SCENES=${ABL_SCENES:-1000}; WSEED=${ABL_WORLD_SEED:-0}
MAX_STEPS=${ABL_MAX_STEPS:-0}; DOC=${ABL_DOC:-docs/ablations.md}; PROCS=${ABL_PROCS:-2}
ROWS=${ABL_ROWS:-full no-cart separate-cart no-agent-loss no-bev-loss no-aux-losses mlp-head transformer-head lstm-head steps-1 steps-4 anchors-10 anchors-40}
mkdir -p "$OUT/bin" "$OUT/configs" "$OUT/runs" "$OUT/eval"
# A private copy of the executable and its tensor module: rebuilding build/ during the study
# cannot replace a library under a running training.
cp "$BUILD/prix" "$BUILD/libprix_tensor.so" "$OUT/bin/"
PRIX="$OUT/bin/prix"
log() { echo "[$(date -u +%H:%M:%S)] $*"; }
t_start=$(date +%s)

# 1. the curated world, as `prix demo` makes it (configs/world/default.yaml, NAVSIM's curation)
W="$OUT/world"
if [ ! -f "$W/manifest.json" ]; then
  log "world: $SCENES curated scenes, seed $WSEED"
  "$PRIX" world generate --config configs/world/default.yaml --curate --scenes "$SCENES" --seed "$WSEED" --threads 2 \
    --no-progress --out "$W" > "$OUT/world.log"
fi

# 2. k-means anchors on the training split (20 = prix-tiny's, 10 and 40 for the anchor rows)
for k in 10 20 40; do
  [ -f "$OUT/anchors_$k.safetensors" ] || "$PRIX" anchors --data "world:$W" --split train --k "$k" --seed 0 \
    --out "$OUT/anchors_$k.safetensors" > /dev/null
done

# 3. configs: prix-tiny / tiny.yaml with one change each
model_yaml() {  # row -> model config path
  local row=$1 f="$OUT/configs/$1.model.yaml"
  grep -q "^cart_mode: shared" configs/model/prix-tiny.yaml || { echo "ablations: prix-tiny.yaml has no 'cart_mode: shared' line" >&2; exit 1; }
  case $row in
    no-cart) sed 's/^cart_mode: shared/cart_mode: none/' configs/model/prix-tiny.yaml > "$f" ;;
    separate-cart) sed 's/^cart_mode: shared/cart_mode: separate/' configs/model/prix-tiny.yaml > "$f" ;;
    mlp-head | transformer-head | lstm-head) { cat configs/model/prix-tiny.yaml; echo "planner: ${row%-head}"; } > "$f" ;;
    anchors-10) { cat configs/model/prix-tiny.yaml; echo "num_anchors: 10"; } > "$f" ;;
    anchors-40) { cat configs/model/prix-tiny.yaml; echo "num_anchors: 40"; } > "$f" ;;
    *) cp configs/model/prix-tiny.yaml "$f" ;;
  esac
  echo "$f"
}
recipe_yaml() {  # row -> training recipe path
  local row=$1 f="$OUT/configs/$1.train.yaml" anchors="$OUT/anchors_20.safetensors"
  case $row in anchors-10) anchors="$OUT/anchors_10.safetensors" ;; anchors-40) anchors="$OUT/anchors_40.safetensors" ;;
    mlp-head | transformer-head | lstm-head) anchors="" ;; esac
  local s="s|^anchors: .*|anchors: \"$anchors\"|; s|^val_every_epochs: .*|val_every_epochs: 0|;"
  s+=" s|^checkpoint_every_epochs: .*|checkpoint_every_epochs: 1000|; s|^max_steps_per_epoch: .*|max_steps_per_epoch: $MAX_STEPS|;"
  case $row in
    no-agent-loss) s+=" s|^  agent_class_weight: .*|  agent_class_weight: 0.0|; s|^  agent_box_weight: .*|  agent_box_weight: 0.0|;" ;;
    no-bev-loss) s+=" s|^  bev_semantic_weight: .*|  bev_semantic_weight: 0.0|;" ;;
    no-aux-losses) s+=" s|^  agent_class_weight: .*|  agent_class_weight: 0.0|; s|^  agent_box_weight: .*|  agent_box_weight: 0.0|;"
      s+=" s|^  bev_semantic_weight: .*|  bev_semantic_weight: 0.0|;" ;;
  esac
  local batch
  batch=$(sed -n 's/^batch_size: *\([0-9]*\).*/\1/p' configs/train/tiny.yaml)
  [ -n "$batch" ] && [ $((batch % PROCS)) -eq 0 ] ||
    { echo "ablations: configs/train/tiny.yaml's batch_size '$batch' does not split over $PROCS processes" >&2; exit 1; }
  s+=" s|^batch_size: .*|batch_size: $((batch / PROCS))|;"
  sed "$s" configs/train/tiny.yaml > "$f"
  for key in anchors val_every_epochs checkpoint_every_epochs max_steps_per_epoch batch_size "  agent_class_weight" "  bev_semantic_weight"; do
    grep -q "^$key: " "$f" || { echo "ablations: configs/train/tiny.yaml has no '$key:' line" >&2; exit 1; }
  done
  echo "$f"
}

# 4. train and score
score() {  # name checkpoint [extra eval args...]
  local name=$1 ck=$2; shift 2
  [ -f "$OUT/eval/$name/summary.json" ] && return 0
  "$PRIX" eval --data "world:$W" --split test --agent "checkpoint:$ck" --threads 2 --no-progress --worst 0 --no-report \
    --out "$OUT/eval/$name" "$@" > "$OUT/eval/$name.log" 2>&1 ||
    { echo "ablations: scoring $name failed ($OUT/eval/$name.log):" >&2; tail -3 "$OUT/eval/$name.log" >&2; exit 1; }
}
for row in $ROWS; do
  for seed in $SEEDS; do
    case $row in
      steps-1 | steps-4) continue ;;  # inference-only rows, below
    esac
    name="$row.s$seed"; run="$OUT/runs/$name"
    if [ ! -f "$OUT/eval/$name/summary.json" ]; then
      if [ ! -f "$run/checkpoints/final.safetensors" ]; then
        rm -rf "$run"
        log "train $name ($EPOCHS epochs)"
        t0=$(date +%s)
        "$PRIX" train --model "$(model_yaml "$row")" --train "$(recipe_yaml "$row")" --data "world:$W" --out "$run" \
          --seed "$seed" --epochs "$EPOCHS" --procs "$PROCS" --threads 1 > "$OUT/runs/$name.log" 2>&1 ||
          { echo "ablations: training $name failed ($OUT/runs/$name.log):" >&2; tail -3 "$OUT/runs/$name.log" >&2; exit 1; }
        echo "$(( $(date +%s) - t0 ))" > "$run/train_seconds"
      fi
      score "$name" "$run/checkpoints/final.safetensors"
      log "  $name: PDMS $(python3 -c "import json,sys;print(round(json.load(open(sys.argv[1]))['PDMS_100'],1))" "$OUT/eval/$name/summary.json")"
    fi
  done
done
for row in $ROWS; do
  case $row in steps-1 | steps-4) ;; *) continue ;; esac
  for seed in $SEEDS; do
    ck="$OUT/runs/full.s$seed/checkpoints/final.safetensors"
    [ -f "$ck" ] || { echo "ablations: $row needs the full model's run full.s$seed (put 'full' in ABL_ROWS)" >&2; exit 1; }
    score "$row.s$seed" "$ck" --denoising-steps "${row#steps-}"
  done
done
wall=$(( $(date +%s) - t_start ))

# 5. table + chart into the docs
python3 bench/ablations_report.py --out "$OUT" --doc "$DOC" --chart docs/images/ablations.png --rows "$ROWS" \
  --seeds "$SEEDS" --epochs "$EPOCHS" --procs "$PROCS" --wall "$wall" --world "$W"
log "done in $((wall / 60)) min: $DOC"
