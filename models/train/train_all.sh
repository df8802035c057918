#!/usr/bin/env bash
# Trains every shipped model from scratch on 2 CPU cores, then exports them (run from
# models/train, after `lidarpose dataset`; logs under runs/<name>/train.log).
#   bash train_all.sh ../../out/ds240 ../../out/dsdrone240 [../../out/dataset-paper]
# Per scenario the CNN-LSTM and the CNN-only train side by side, one core each, on the same
# wall-clock budget (MINUTES, default 40), so the comparison is at equal training time.
set -euo pipefail
lunar_data=${1:?lunar dataset folder}
drone_data=${2:-$1}
paper_data=${3:-}
py=.venv/bin/python
minutes=${MINUTES:-40}
train() { # name preset scenario data [extra...]
  local name=$1 preset=$2 scenario=$3 data=$4; shift 4
  mkdir -p runs/$name
  echo "== $name: $preset on $scenario, $minutes min budget, 1 thread ($(date -u +%H:%M:%S))"
  /usr/bin/time -v $py train.py --data "$data" --scenario $scenario --preset $preset \
    --minutes $minutes --threads 1 --out runs/$name "$@" > runs/$name/train.log 2>&1
  $py export.py --checkpoint runs/$name/best.pt --out runs/$name/model.onnx
}
# SCENARIOS="lunar-descent" trains only that scenario's models.
scenarios=${SCENARIOS:-"lunar-descent drone-mockup"}
has() { [[ " $scenarios " == *" $1 "* ]]; }
if has lunar-descent; then
  train flight-lunar flight lunar-descent "$lunar_data" & a=$!
  train cnn-only-lunar cnn-only lunar-descent "$lunar_data" & b=$!
  wait $a; wait $b
fi
if has drone-mockup; then
  # The VLP-16's boresight plane has gaps between its rings: the `-sparse` presets.
  train flight-drone flight-sparse drone-mockup "$drone_data" & a=$!
  train cnn-only-drone cnn-only-sparse drone-mockup "$drone_data" & b=$!
  wait $a; wait $b
fi
# The paper preset (Table 3 exactly, 768x32 input) needs a 128x32 dataset: a short run.
if [[ -n $paper_data ]]; then
  minutes=6 train paper-lunar paper lunar-descent "$paper_data" --max-steps 40 --val-sequences 2 --batch 2 --seq-len 8
fi
echo "== all done ($(date -u +%H:%M:%S))"
