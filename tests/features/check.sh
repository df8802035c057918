#!/usr/bin/env bash
# Every build that CI runs must resolve each shared dependency with the same features as the
# workspace test build: with resolver 2 a dev-dependency's features reach only the builds
# that include dev-dependencies, and one differing feature (proptest turned on bit-vec's
# `default`, which tract-core uses) made the demo, the header test and the verification
# binary rebuild tract: a cold clean-clone .ci/run took 23 min 15 s with those rebuilds and
# 13 min 23 s without. This compares the resolved feature sets without building anything
# (`cargo tree`), for the builds in .ci/run; workspace-hack/ carries the fix.
set -euo pipefail
# One collation for sort and join.
export LC_ALL=C
cd "$(dirname "$0")/../.."

resolved() {
  # One line per external package: "name@version [features] [features]...", all the feature
  # sets it is built with (a package can be built twice, for the host and the target).
  # Workspace members, whose features are meant to differ, are left out.
  cargo tree "$@" --format '{p} [{f}]' --prefix none |
    sed 's/ (\*)$//' | grep -v ' (/' | grep -v '^$' | sort -u |
    awk '{ key = $1 "@" $2; $1 = ""; $2 = ""; sub(/^  /, ""); sets[key] = sets[key] " " $0 }
         END { for (k in sets) print k sets[k] }' | sort
}

status=0
# $1: the build's name; $2: its edges; the rest: the package selection. Run twice: on the
# target side alone (normal and dev edges, where a package has one feature set per build)
# and with build-dependencies too (host-side sets then show beside the target's).
check() {
  local name="$1" edges="$2"; shift 2
  local ref_edges="normal,build,dev" target_edges="${edges/,build/}"
  for side in "target side" "with build-dependencies"; do
    local reference other diff
    reference="$(mktemp)"
    other="$(mktemp)"
    if [[ $side == "target side" ]]; then
      resolved --workspace -e normal,dev >"$reference"
      resolved "$@" -e "$target_edges" >"$other"
    else
      resolved --workspace -e "$ref_edges" >"$reference"
      resolved "$@" -e "$edges" >"$other"
    fi
    # Packages in both graphs that this build makes with a feature set the test build does
    # not (a second build of the package and of everything above it).
    diff="$(join -j1 -t $'\t' <(sed 's/ /\t/' "$reference") <(sed 's/ /\t/' "$other") |
            awk -F'\t' '{
              n = split($3, sets, "] ?"); extra = ""
              for (i = 1; i <= n; i++) if (sets[i] != "" && index($2 "]", sets[i] "]") == 0) extra = extra " " sets[i] "]"
              if (extra != "") print "  " $1 ":" extra " (the workspace test build has" $2 ")" }')"
    rm -f "$reference" "$other"
    if [[ -n $diff ]]; then
      echo "$name ($side) resolves shared dependencies with other features than the workspace test build; add them to workspace-hack/Cargo.toml:"
      echo "$diff"
      status=1
    fi
  done
}
check "the demo (cargo run -p lidarpose-cli)" normal,build -p lidarpose-cli
check "the header test (cargo test -p lidarpose-capi)" normal,build,dev -p lidarpose-capi
check "golden and timing (cargo run -p lidarpose-verify)" normal,build -p lidarpose-verify
check "the Python package (maturin: cargo rustc -p lidarpose-python)" normal,build -p lidarpose-python
[[ $status == 0 ]] && echo "feature sets agree across the CI builds"
exit $status
