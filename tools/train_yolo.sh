#!/usr/bin/env bash
# Retrains the shipped YOLO-OBB detector from scratch on CPU:
#   1. builds the extension (the generator rasterises through bevstruct.Rasterizer),
#   2. generates the seeded dataset rendered from simulated scans (bevstruct.yolo_data),
#   3. trains the model sizes (seeded; from scratch, resumable: rerun with the same WORK_DIR to continue),
#   4. evaluates on the held-out split and exports MODELS_DIR/yolo_obb.onnx (the first size at 640 px,
#      the runner's default) and MODELS_DIR/yolo_obb_<size>.onnx (320 px).
# Usage: tools/train_yolo.sh [WORK_DIR]   (default /tmp/bevstruct_yolo; ~40 min for xs on a free 2-core machine)
# Env: SIZES="xs" (add s for the larger alternative), N_TRAIN=8000 N_VAL=800 SEED=7 THREADS=1
#      RECIPE=plain (the generator's defaults: the shipped models) or robust (the domain-randomised
#      data of step 2, measured and not shipped: MODEL_CARD.md), PLANS_PER_FAMILY=100
#      (THREADS per run; the runs go in parallel); MODELS_DIR (default python/bevstruct/models/), RUNS_DIR
#      (default build/train_runs); EPOCHS_XS EPOCHS_S1 EPOCHS_S2 LIMIT_S1 to smoke-test it small:
#      MODELS_DIR=/tmp/m N_TRAIN=64 N_VAL=16 EPOCHS_XS=1 tools/train_yolo.sh /tmp/w
# Recipes (python/bevstruct/models/MODEL_CARD.md):
#   xs (the default model): 24 epochs on all 8000 images, IoU-aware class targets, from scratch;
#   s: 2 epochs on the first 5000 images with binary targets, then to epoch 8 on all 8000 with
#      IoU-aware targets (the two stages the shipped s went through).
set -euo pipefail
ROOT="$(cd "$(dirname "$0")/.." && pwd)"
WORK="${1:-/tmp/bevstruct_yolo}"
PY="${PYTHON:-$ROOT/.venv/bin/python}"   # bash tools/setup_venv.sh dev,train
SIZES="${SIZES:-xs}"
N_TRAIN="${N_TRAIN:-8000}"
N_VAL="${N_VAL:-800}"
SEED="${SEED:-7}"
RECIPE="${RECIPE:-plain}"
PLANS_PER_FAMILY="${PLANS_PER_FAMILY:-100}"
THREADS="${THREADS:-1}"
MODELS="${MODELS_DIR:-$ROOT/python/bevstruct/models}"  # where the ONNX files go (shipped in the package)
RUNS="${RUNS_DIR:-$ROOT/build/train_runs}"    # checkpoints and logs (never committed)
EPOCHS_XS="${EPOCHS_XS:-24}"                  # the shipped recipe; smaller only to smoke-test this script
EPOCHS_S1="${EPOCHS_S1:-2}"
EPOCHS_S2="${EPOCHS_S2:-8}"
LIMIT_S1="${LIMIT_S1:-5000}"
mkdir -p "$WORK/pkg/bevstruct"

# 1. extension + pure-Python package in a private folder (never into python/bevstruct/)
cmake -S "$ROOT" -B "$WORK/build" -G Ninja -DCMAKE_BUILD_TYPE=Release -DBEVSTRUCT_BUILD_TESTS=OFF \
  -DBEVSTRUCT_BUILD_EXAMPLES=OFF -DBEVSTRUCT_BUILD_BENCHMARKS=OFF -DPYTHON_EXECUTABLE=$PY \
  -DCMAKE_INTERPROCEDURAL_OPTIMIZATION=OFF -DBEVSTRUCT_PYTHON_OUTPUT_DIR="$WORK/pkg/bevstruct" >/dev/null
cmake --build "$WORK/build" --target _core -j2
cp -r "$ROOT"/python/bevstruct/. "$WORK/pkg/bevstruct/"
export PYTHONPATH="$WORK/pkg"

# 2. data: the simulator's generator (2 C++ threads); sample i is a pure function of (seed, i).
#    RECIPE=robust: YoloDataConfig.robust(), with the robustness benchmark's tuning families as
#    external plans (seeds outside the benchmark's); RECIPE=plain: the generator's defaults.
if [ ! -f "$WORK/data/dataset.json" ]; then
  case $RECIPE in
    robust)
      $PY "$ROOT/benchmarks/robustness/training_plans.py" --out "$WORK/plans" --per-family "$PLANS_PER_FAMILY"
      $PY -c "import glob; from bevstruct import yolo_data as y; y.write_yolo_dataset('$WORK/data', n_train=$N_TRAIN, n_val=$N_VAL, seed=$SEED, threads=2, progress=False, plans=sorted(glob.glob('$WORK/plans/*.json')), config=y.YoloDataConfig.robust(seed=$SEED))" ;;
    plain)
      $PY -c "from bevstruct import yolo_data; yolo_data.write_yolo_dataset('$WORK/data', n_train=$N_TRAIN, n_val=$N_VAL, seed=$SEED, threads=2, progress=False)" ;;
    *) echo "train_yolo.sh: unknown RECIPE $RECIPE (robust or plain)" >&2; exit 1 ;;
  esac
fi

# 3. training (resumable with --resume; the runs go to RUNS_DIR/<size>)
mkdir -p "$RUNS"
train() {  # size, extra args...
  local s=$1
  shift
  $PY -m bevstruct.train.train_yolo train --data "$WORK/data" --out "$RUNS/$s" --size "$s" \
    --threads "$THREADS" --seed 0 --eval-limit 100 --resume "$@"
}
# From scratch on the first run with this WORK_DIR: the committed run folder is cleared (git
# restores it); a rerun with the same WORK_DIR resumes from the last epoch checkpoint instead.
for s in $SIZES; do
  if [ ! -f "$WORK/started_$s" ]; then
    rm -rf "$RUNS/$s"
    touch "$WORK/started_$s"
  fi
done
for s in $SIZES; do
  case $s in
    xs) train xs --epochs "$EPOCHS_XS" --limit "$N_TRAIN" --cls-target iou --eval-every 4 > "$RUNS/xs.log" 2>&1 & ;;
    s) { train s --epochs "$EPOCHS_S1" --limit "$LIMIT_S1" --cls-target binary --eval-every 1 > "$RUNS/s.log" 2>&1 &&
         train s --epochs "$EPOCHS_S2" --limit "$N_TRAIN" --cls-target iou --eval-every 2 > "$RUNS/s_stage2.log" 2>&1; } & ;;
    *) echo "train_yolo.sh: unknown size $s" >&2; exit 1 ;;
  esac
done
wait

# 4. held-out evaluation (all val images, at the runner's default threshold 0.4) and export
#    (the default model is the first size)
first=1
for s in $SIZES; do
  $PY -m bevstruct.train.train_yolo eval --ckpt "$RUNS/$s/ema_last.pt" --data "$WORK/data" --conf 0.4 \
    --json "$RUNS/$s/val_metrics.json"
  $PY -m bevstruct.train.train_yolo export --ckpt "$RUNS/$s/ema_last.pt" \
    --onnx "$MODELS/yolo_obb_$s.onnx" --input-px 320
  if [ $first = 1 ]; then  # the default: the same weights at 640 px (±16 m at 5 cm/px, the runner's default)
    $PY -m bevstruct.train.train_yolo export --ckpt "$RUNS/$s/ema_last.pt" --onnx "$MODELS/yolo_obb.onnx" --input-px 640
    first=0
  fi
  for px in 256 384 640; do  # other input sizes, for benchmarks/bench_yolo.cpp only
    mkdir -p "$WORK/bench_models"
    $PY -m bevstruct.train.train_yolo export --ckpt "$RUNS/$s/ema_last.pt" \
      --onnx "$WORK/bench_models/yolo_obb_${s}_$px.onnx" --input-px $px
  done
done
echo "$MODELS/yolo_obb.onnx written"
