#!/usr/bin/env bash
# Rebuild the shipped keypoint detector (sample_data/models/medkit_box_bottle/) from scratch, only with
# softdrone's own commands: annotate synth (a domain-randomised training set + a held-out test set per object)
# -> annotate merge (one dataset over the three objects' keypoints) -> train fit -> train eval (on the
# held-out set, at the 912x256 scale, per object) -> train export (INT8 ONNX, calibrated on the training set).
#
# One ResNet-18 over all three objects' keypoints (channels "<object>/<keypoint>"): the flight picks the
# flown object's channels by name. One 12 MB INT8 network instead of three (the issue's 25 MB budget).
#
#   make models                          # the shipped settings (about 2.1 h on 2 CPU cores)
#   MODELS_TINY=1 make models MODELS_OUT=/tmp/models   # smoke run: minutes, a useless model
#
# Settings (environment): OBJECTS, MODELS_OUT (default sample_data/models), MODELS_WORK (build/models),
# TRAIN_FRAMES, TRAIN_SCENES, TEST_FRAMES, TEST_SCENES (per object), TRAIN_SIZE, TEST_SIZE, INPUT_SIZE,
# UPSAMPLE, WARMUP_STDEV, WARMUP_EPOCHS, WARMUP_IMAGES, WARMUP_VAL, EPOCHS, LR_STEPS, BATCH, WORKERS, STDEV,
# PEAK_WEIGHT, MAX_MINUTES, MAX_VAL, FT_EPOCHS, FT_LR_STEPS, FT_MAX_MINUTES, PRECISION, SEED, NAME.
set -euo pipefail
cd "$(dirname "$0")/.."

SD=${SOFTDRONE:-.venv/bin/softdrone}
OBJECTS=${OBJECTS:-medkit box bottle}
OUT=${MODELS_OUT:-sample_data/models}
WORK=${MODELS_WORK:-build/models}
SEED=${SEED:-0}
PRECISION=${PRECISION:-int8}
if [[ "${MODELS_TINY:-0}" == 1 ]]; then   # smoke run of the whole chain (the model detects nothing useful)
  : "${TRAIN_FRAMES:=6}" "${TRAIN_SCENES:=2}" "${TEST_FRAMES:=2}" "${TEST_SCENES:=1}" "${TRAIN_SIZE:=320x180}"
  : "${TEST_SIZE:=320x180}" "${INPUT_SIZE:=114x32}" "${UPSAMPLE:=8}" "${EPOCHS:=1}" "${LR_STEPS:=[]}"
  : "${BATCH:=4}" "${WORKERS:=0}" "${MAX_VAL:=8}" "${WARMUP_EPOCHS:=1}" "${WARMUP_IMAGES:=8}" "${WARMUP_VAL:=4}"
  : "${FT_EPOCHS:=1}" "${FT_LR_STEPS:=[]}"
fi
TRAIN_FRAMES=${TRAIN_FRAMES:-1200}   # per object: 48 domain-randomised scenes x 25 flight-like views
TRAIN_SCENES=${TRAIN_SCENES:-48}
TEST_FRAMES=${TEST_FRAMES:-120}      # held out: other seeds, other backgrounds
TEST_SCENES=${TEST_SCENES:-12}
TRAIN_SIZE=${TRAIN_SIZE:-640x360}    # its bottom half (640x180) is downscaled to the 456x128 input
TEST_SIZE=${TEST_SIZE:-1280x720}     # the D455 frame: errors reported at the paper's 912x256 scale
INPUT_SIZE=${INPUT_SIZE:-456x128}    # the flight input (CPU); the paper's 912x256 needs a GPU to train
UPSAMPLE=${UPSAMPLE:-64}
WARMUP_STDEV=${WARMUP_STDEV:-0.15}
WARMUP_EPOCHS=${WARMUP_EPOCHS:-4}
WARMUP_IMAGES=${WARMUP_IMAGES:-800}  # per warm-up epoch
WARMUP_VAL=${WARMUP_VAL:-150}
EPOCHS=${EPOCHS:-12}
LR_STEPS=${LR_STEPS:-[9,11]}        # trt_pose's step schedule, shortened to the epochs a CPU affords
BATCH=${BATCH:-16}
WORKERS=${WORKERS:-1}
STDEV=${STDEV:-0.1}                  # cmap sigma / map height (trt_pose 0.025; see the stages below)
PEAK_WEIGHT=${PEAK_WEIGHT:-10}
MAX_MINUTES=${MAX_MINUTES:-55}
MAX_VAL=${MAX_VAL:-300}              # validation images per epoch (of 720): the held-out test set judges
FT_EPOCHS=${FT_EPOCHS:-10}           # stage 3: a second full-data pass from stage 2, learning rate stepped again
FT_LR_STEPS=${FT_LR_STEPS:-[6,9]}
FT_MAX_MINUTES=${FT_MAX_MINUTES:-50}
NAME=${NAME:-$(echo "$OBJECTS" | tr ' ' '_')}

mkdir -p "$WORK"
cmds="$WORK/commands.txt"
: > "$cmds"
run() { echo "+ $*" | tee -a "$cmds"; "$@"; }
start=$(date +%s)
trains=() tests=()
for obj in $OBJECTS; do
  run "$SD" annotate synth "$WORK/$obj/train" --coco-only --object "$obj" --frames "$TRAIN_FRAMES" \
      --scenes "$TRAIN_SCENES" --size "$TRAIN_SIZE" --seed "$SEED" --role train --overwrite
  run "$SD" annotate synth "$WORK/$obj/test" --coco-only --object "$obj" --frames "$TEST_FRAMES" \
      --scenes "$TEST_SCENES" --size "$TEST_SIZE" --seed "$SEED" --role test --overwrite
  trains+=("$WORK/$obj/train") tests+=("$WORK/$obj/test")
done
run "$SD" annotate merge "$WORK/all/train" "${trains[@]}" --overwrite
run "$SD" annotate merge "$WORK/all/test" "${tests[@]}" --overwrite
# trt_pose's loss is a plain MSE on the cmap, and the all-zero map is a deep minimum of it: from scratch at stdev
# 0.075 the network still predicted nothing after 4 full epochs (11,500 images, val loss 0.00218 -> 0.00216).
# Stage 1 (warm-up, 800 images per epoch) trains wide peaks (stdev 0.15: a 4.8-pixel gaussian on the 32-row
# map), which leave the plateau in ~3,000 images. Stage 2 starts from it (--init) on every image with narrower
# peaks and the foreground-weighted cmap loss (targets.peak_weight 10): without the weight the full-data run
# fell back to the all-zero map within one epoch, at stdev 0.075 and at 0.15 alike.
run "$SD" train fit "$WORK/all/train" --out "$WORK/all/warmup" --input-size "$INPUT_SIZE" --upsample-channels "$UPSAMPLE" \
    --stdev "$WARMUP_STDEV" --epochs "$WARMUP_EPOCHS" --batch-size "$BATCH" --workers "$WORKERS" --seed "$SEED" \
    --set "lr_steps=[100]" --set "max_val_images=$WARMUP_VAL" --set "max_train_images=$WARMUP_IMAGES" --overwrite
run "$SD" train fit "$WORK/all/train" --out "$WORK/all/run" --init "$WORK/all/warmup" --stdev "$STDEV" \
    --epochs "$EPOCHS" --batch-size "$BATCH" --workers "$WORKERS" --seed "$SEED" --max-minutes "$MAX_MINUTES" \
    --set "lr_steps=$LR_STEPS" --set "targets.peak_weight=$PEAK_WEIGHT" --set "max_val_images=$MAX_VAL" --overwrite
# Stage 3: stage 2 was still improving at its time limit; a second pass from its weights with the learning rate
# stepped again (the shipped model's stage 2 had the labels before softdrone_core.symmetry; this stage, on the
# canonical labels, took its held-out median from 13.6 px to the figure in eval.json).
run "$SD" train fit "$WORK/all/train" --out "$WORK/all/run3" --init "$WORK/all/run" --stdev "$STDEV" \
    --epochs "$FT_EPOCHS" --batch-size "$BATCH" --workers "$WORKERS" --seed "$SEED" --max-minutes "$FT_MAX_MINUTES" \
    --set "lr_steps=$FT_LR_STEPS" --set "targets.peak_weight=$PEAK_WEIGHT" --set "max_val_images=$MAX_VAL" --overwrite
run "$SD" train eval "$WORK/all/run3" "$WORK/all/test" --out "$WORK/all/eval_test" --overwrite
run "$SD" train export "$WORK/all/run3" --format onnx --precision "$PRECISION" --calibration "$WORK/all/train" \
    --out "$WORK/all/export" --overwrite
# the shipped folder: the model, its training record, the held-out evaluation with the compact choice's cost
dst="$OUT/$NAME"
rm -rf "$dst.partial" && mkdir -p "$dst.partial"
cp "$WORK/all/export/model.json" "$WORK/all/export/model.onnx" "$WORK/all/run3/config.yaml" "$WORK/all/run3/metrics.csv" \
   "$cmds" "$dst.partial/"
cp "$WORK/all/eval_test/error_vs_distance.png" "$dst.partial/" 2>/dev/null || true
.venv/bin/python - "$WORK/all/eval_test/eval.json" "$WORK/all/export/model.json" "$dst.partial/eval.json" \
    "$(( $(date +%s) - start ))" <<'PY'
import json, sys
ev, meta = json.load(open(sys.argv[1])), json.load(open(sys.argv[2]))
ev["held_out_test_set"] = "rendered with annotate synth --role test: seeds and backgrounds never used in training"
ev["compact"] = meta.get("compact") or {"precision": meta.get("precision", "fp32")}
ev["build_seconds"] = int(sys.argv[4])
json.dump(ev, open(sys.argv[3], "w"), indent=2)
PY
rm -rf "$dst" && mv "$dst.partial" "$dst"
echo "built $dst in $(( $(date +%s) - start )) s"
