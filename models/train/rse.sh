#!/usr/bin/env bash
# The paper's range, slope and elevation modality (issue #21): trains the two RSE presets on
# the lunar split, evaluates them on validation (selection) and test (reported as measured),
# exports them, ships flight_rse.onnx with its onnxruntime goldens, and writes the paper
# preset's goldens beside its (unshipped, 1 GB) model under out/. Run from models/train after
#   lidarpose dataset --out out/dsrse240 --trajectories 240 --scenario lunar-descent --modality rse
#   lidarpose dataset --out out/dsrse240_paper --trajectories 240 --scenario lunar-descent \
#     --modality rse --plane-h 128 --plane-w 64
# as  bash rse.sh ../../out/dsrse240 ../../out/dsrse240_paper
# Logs under runs/<name>/. PAPER_MINUTES (default 12) bounds the paper preset's short run:
# 255 M parameters train at about 11 steps a minute on one core of this VM.
set -euo pipefail
data=${1:?the 64 x 64 rse dataset}
paper_data=${2:-}
py=.venv/bin/python
run() { # name preset data [extra...]
  local name=$1 preset=$2 d=$3; shift 3
  mkdir -p runs/$name
  echo "== $name: $preset ($(date -u +%H:%M:%S))"
  /usr/bin/time -v $py train.py --data "$d" --scenario lunar-descent --preset $preset --threads 1 \
    --out runs/$name "$@" > runs/$name/train.log 2>&1
}
run flight-rse-lunar flight-rse "$data" --minutes 35
for split in val test; do
  $py evaluate.py --data "$data" --checkpoint runs/flight-rse-lunar/best.pt --split $split \
    --out runs/flight-rse-lunar/${split}_report.json > /dev/null
done
$py export.py --checkpoint runs/flight-rse-lunar/best.pt --out ../flight_rse.onnx
first_test=$(python3 -c "import json; print(next(e['name'] for e in json.load(open('$data/index.json')) if e['split']=='test'))")
rm -f ../golden/flight_rse_outputs.npz
$py golden.py --data "$data" --sequence "$first_test" --name lunar_rse --models ../flight_rse.onnx --out ../golden
if [[ -n $paper_data ]]; then
  run paper-rse-lunar paper-rse "$paper_data" --minutes "${PAPER_MINUTES:-12}" --max-steps 200 \
    --batch 2 --seq-len 8 --val-sequences 2
  $py evaluate.py --data "$paper_data" --checkpoint runs/paper-rse-lunar/best.pt --split test \
    --out runs/paper-rse-lunar/test_report.json > /dev/null
  mkdir -p ../../out/paper_rse_models
  $py export.py --checkpoint runs/paper-rse-lunar/best.pt --out ../../out/paper_rse_models/paper_rse.onnx
  $py golden.py --data "$paper_data" --sequence "$first_test" --name lunar_paper_rse \
    --models ../../out/paper_rse_models/paper_rse.onnx --out ../../out/paper_rse_models/golden
fi
echo "== done ($(date -u +%H:%M:%S))"
