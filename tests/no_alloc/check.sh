#!/usr/bin/env bash
# Proves that the no_std frame path of lidarpose-core links without an allocator.
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
cd "$here"
export CARGO_TARGET_DIR="$here/target"

echo "no_alloc: building the no_std staticlib (no global allocator)"
cargo build --release --locked --quiet
lib="$CARGO_TARGET_DIR/release/liblidarpose_no_alloc_check.a"

if nm "$lib" 2>/dev/null | grep -E ' U (__rust_alloc|__rust_dealloc|__rust_realloc|__rg_alloc|malloc|free)$'; then
  echo "no_alloc: FAIL: the library needs an allocator (symbols above)" >&2
  exit 1
fi

echo "no_alloc: negative control: the same library with 'extern crate alloc' must not link"
log="$(mktemp)"
if cargo build --release --locked --quiet --features with-alloc >"$log" 2>&1; then
  echo "no_alloc: FAIL: the with-alloc control built, so the check has no teeth" >&2
  exit 1
fi
if ! grep -q "no global memory allocator found" "$log"; then
  echo "no_alloc: FAIL: the control failed for another reason:" >&2
  cat "$log" >&2
  exit 1
fi

echo "no_alloc: linking the staticlib into a C program"
gcc -std=c11 -Wall -Wextra -Werror -O2 -o "$CARGO_TARGET_DIR/no_alloc_main" main.c "$lib"
"$CARGO_TARGET_DIR/no_alloc_main"
echo "no_alloc: ok"
