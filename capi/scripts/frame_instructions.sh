#!/usr/bin/env bash
# Instruction count of each engine frame under callgrind (deterministic, unlike wall time),
# and their spread across frames with different inputs of the same size.
#   bash capi/scripts/frame_instructions.sh [FRAMES]
# Frame 0 (the reset frame: projection only) and frame 1 (the first inference) are reported
# but left out of the spread.
set -euo pipefail
cd "$(dirname "$0")/../.."
frames=${1:-12}
cargo build --release -p lidarpose-capi --example frame_instructions
dir=$(mktemp -d)
valgrind --tool=callgrind --callgrind-out-file="$dir/cg.out" --collect-atstart=no \
  --toggle-collect='frame_instructions::frame' --dump-after='frame_instructions::frame' \
  "${CARGO_TARGET_DIR:-target}/release/examples/frame_instructions" "$frames" > "$dir/stdout" 2> "$dir/stderr"
counts=()
for f in $(ls "$dir"/cg.out.* | sort -t. -k3 -n); do
  ir=$(awk '/^summary:/ {print $2}' "$f")
  [[ -n $ir && $ir != 0 ]] && counts+=("$ir")
done
printf '%s\n' "${counts[@]}" | awk -v n="${#counts[@]}" '
  { ir[NR] = $1; printf "frame %2d: %12d instructions\n", NR - 1, $1 }
  END {
    lo = hi = ir[3]; s = 0
    for (i = 3; i <= n; i++) { if (ir[i] < lo) lo = ir[i]; if (ir[i] > hi) hi = ir[i]; s += ir[i] }
    m = s / (n - 2)
    printf "frames 2..%d: mean %.0f, min %d, max %d, spread (max-min)/mean %.4f %%\n", n - 1, m, lo, hi, 100 * (hi - lo) / m
  }'
rm -rf "$dir"
