#!/usr/bin/env bash
# Trains every shipped model from scratch on 2 CPU cores, one after another, then exports
# them (run from models/train, after `lidarpose dataset`; logs under runs/<name>/train.log).
#   bash train_all.sh ../../out/dataset ../../out/dataset-paper
set -euo pipefail
data=${1:?dataset folder}
paper_data=${2:-$1}
py=.venv/bin/python
train() { # name preset scenario minutes [extra...]
  local name=$1 preset=$2 scenario=$3 minutes=$4; shift 4
  mkdir -p runs/$name
  echo "== $name: $preset on $scenario, $minutes min budget ($(date -u +%H:%M:%S))"
  /usr/bin/time -v $py train.py --data "$data" --scenario $scenario --preset $preset \
    --minutes $minutes --out runs/$name "$@" > runs/$name/train.log 2>&1
  $py export.py --checkpoint runs/$name/best.pt --out runs/$name/model.onnx
}
# SCENARIOS="lunar-descent" trains only that scenario's models.
scenarios=${SCENARIOS:-"lunar-descent drone-mockup"}
has() { [[ " $scenarios " == *" $1 "* ]]; }
! has lunar-descent || train flight-lunar flight lunar-descent ${LUNAR_MIN:-40}
! has drone-mockup || train flight-drone flight drone-mockup ${DRONE_MIN:-35}
! has lunar-descent || train cnn-only-lunar cnn-only lunar-descent ${CNN_MIN:-15}
! has drone-mockup || train cnn-only-drone cnn-only drone-mockup ${CNN_MIN:-15}
# The paper preset (Table 3 exactly, 768x32 input) needs the 128x32 dataset: a short run.
[[ ${SKIP_PAPER:-0} == 1 ]] || data=$paper_data train paper-lunar paper lunar-descent 6 --max-steps 40 --val-sequences 2 --batch 2 --seq-len 8
echo "== all done ($(date -u +%H:%M:%S))"
