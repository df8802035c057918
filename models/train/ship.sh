#!/usr/bin/env bash
# After train_all.sh: evaluate every run on the validation split (selection) and the test
# split (reported as measured), copy the exported models into models/ and compute their
# goldens with onnxruntime. Run from models/train:  bash ship.sh ../../out/dataset
# SCENARIOS="lunar-descent" ships only that scenario's two models (the others, their goldens
# and their manifest entries are kept as they are).
set -euo pipefail
data=${1:?dataset folder}
py=.venv/bin/python
scenarios=${SCENARIOS:-"lunar-descent drone-mockup"}
declare -A ship=([flight-lunar]=flight [flight-drone]=flight_drone [cnn-only-lunar]=cnn_only [cnn-only-drone]=cnn_only_drone)
declare -A scenario_of=([flight-lunar]=lunar-descent [cnn-only-lunar]=lunar-descent [flight-drone]=drone-mockup [cnn-only-drone]=drone-mockup)
runs=()
for run in "${!ship[@]}"; do
  [[ " $scenarios " == *" ${scenario_of[$run]} "* ]] && runs+=("$run")
done
for run in "${runs[@]}"; do
  for split in val test; do
    report=runs/$run/${split}_report.json
    # A report newer than its checkpoint is kept (evaluation is the slow part).
    [[ $report -nt runs/$run/best.pt ]] || $py evaluate.py --data "$data" --checkpoint runs/$run/best.pt --split $split --out $report > /dev/null
  done
  cp runs/$run/model.onnx ../${ship[$run]}.onnx
done
first_test() { python3 -c "import json,sys; print(next(e['name'] for e in json.load(open('$data/index.json')) if e['split']=='test' and e['scenario']=='$1'))"; }
for scenario in $scenarios; do
  case $scenario in
    lunar-descent) name=lunar models=(../flight.onnx ../cnn_only.onnx) ;;
    drone-mockup) name=drone models=(../flight_drone.onnx ../cnn_only_drone.onnx) ;;
  esac
  # The input set stays: golden.py keeps its `align` (onnxruntime's features on the contract-1
  # graphs, the oracle of the core's alignment) while its images are the same pairs.
  for m in "${models[@]}"; do rm -f "../golden/$(basename "$m" .onnx)_outputs.npz"; done
  $py golden.py --data "$data" --sequence "$(first_test $scenario)" --name $name --models "${models[@]}" --out ../golden
done
reports=()
for run in "${runs[@]}"; do reports+=(runs/$run/val_report.json runs/$run/test_report.json); done
$py tables.py "${reports[@]}"
