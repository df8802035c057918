#!/usr/bin/env bash
# The flight archive: liblidarpose.a as one prelinked object whose only defined global
# symbols are the C ABI's `lidarpose_*` functions, with a non-executable stack note and no
# LLVM bitcode, stripped of debug information (issue 17, finding 4).
#
#   bash capi/scripts/flight_archive.sh [--keep-debug] IN.a OUT.a
#   e.g. bash capi/scripts/flight_archive.sh target/release/liblidarpose.a \
#          target/release/liblidarpose_flight.a
#
# IN.a is the staticlib cargo builds (`cargo build --release -p lidarpose-capi`). The steps:
#  1. drop the `.llvmbc` / `.llvmcmd` sections: the Rust standard library's precompiled
#     objects (std, core, alloc, compiler_builtins, ...) embed their LLVM bitcode there for
#     cross-language LTO; the system's LLVM gold plugin cannot read it and makes `nm` and
#     `ar` report those members as having no symbols;
#  2. `ld -r` (a relocatable link) of the members the `lidarpose_*` functions reach, rooted
#     at them (`-u`), with `--gc-sections` (what rustc's own links do), COMDAT groups
#     resolved here (`--force-group-allocation`, so nothing is folded with an application's
#     groups), and `-z noexecstack`, which writes a non-executable `.note.GNU-stack`: the 40
#     tract assembly kernels (`*_mmm_*.o`, `*_sigmoid_f32.o`, ...) have no note, which would
#     otherwise give every program an executable stack. `.init_array`, TLS and `.eh_frame`
#     are kept by the linker as in a final link;
#  3. `objcopy --keep-global-symbols` makes every other defined symbol local (Rust-mangled
#     names, tract's unprefixed kernels, compiler-rt builtins such as `__muldc3`): the
#     relocations inside the object still bind to them, but nothing outside sees them, so
#     they cannot clash with libgcc's or the application's. Undefined references (libc,
#     libm, libpthread, libdl, libgcc_s's unwinder) stay undefined. Debug information is
#     stripped unless `--keep-debug`.
# The result is checked (defined globals, bitcode, stack note) before it replaces OUT.a,
# atomically, so that concurrent runs (the tests) never see a partial archive.
#
# Link it with:
#   gcc app.c -I include liblidarpose_flight.a -lpthread -ldl -lm -lrt -lgcc_s -o app
# Tools: binutils (ld, objcopy, nm, readelf, ar); LD, OBJCOPY, NM, READELF and AR override them.
set -euo pipefail

keep_debug=0
if [[ ${1:-} == --keep-debug ]]; then
  keep_debug=1
  shift
fi
if [[ $# -ne 2 ]]; then
  echo "usage: $0 [--keep-debug] IN.a OUT.a" >&2
  exit 2
fi
in=$1
out=$2
LD=${LD:-ld}
OBJCOPY=${OBJCOPY:-objcopy}
NM=${NM:-nm}
READELF=${READELF:-readelf}
AR=${AR:-ar}

[[ -f $in ]] || { echo "$0: $in: no such archive" >&2; exit 1; }
out_dir=$(dirname -- "$out")
mkdir -p -- "$out_dir"
work=$(mktemp -d "${TMPDIR:-/tmp}/lidarpose_flight.XXXXXX")
tmp_out=
trap 'rm -rf -- "$work" ${tmp_out:+"$tmp_out"}' EXIT

# 1. No bitcode.
"$OBJCOPY" --remove-section=.llvmbc --remove-section=.llvmcmd -- "$in" "$work/nobc.a"

# The C ABI: every defined global `lidarpose_*` of the archive.
"$NM" -g --defined-only -- "$work/nobc.a" 2>/dev/null \
  | awk 'NF == 3 && $3 ~ /^lidarpose_/ { print $3 }' | sort -u > "$work/keep.txt"
[[ -s $work/keep.txt ]] || { echo "$0: $in defines no lidarpose_* symbol" >&2; exit 1; }
roots=()
while read -r sym; do roots+=(-u "$sym"); done < "$work/keep.txt"

# 2. One relocatable object, rooted at the C ABI, with a non-executable stack note.
"$LD" -r -z noexecstack --force-group-allocation --gc-sections "${roots[@]}" \
  -o "$work/prelinked.o" "$work/nobc.a"

# 3. Only the C ABI stays global; debug information goes unless asked for.
strip_args=(--strip-debug)
[[ $keep_debug == 1 ]] && strip_args=()
"$OBJCOPY" --keep-global-symbols="$work/keep.txt" "${strip_args[@]}" \
  "$work/prelinked.o" "$work/liblidarpose.o"

# Checks, before the archive is written.
fail() { echo "$0: $*" >&2; exit 1; }
foreign=$("$NM" -g --defined-only -- "$work/liblidarpose.o" \
  | awk 'NF == 3 && $3 !~ /^lidarpose_/ { print $3 }')
[[ -z $foreign ]] || fail "defined globals other than lidarpose_*: $(head -5 <<< "$foreign" | tr '\n' ' ')"
sections=$("$READELF" -SW -- "$work/liblidarpose.o")
! grep -qE '\] \.llvm(bc|cmd) ' <<< "$sections" || fail "bitcode left in the object"
stack=$(grep -E '\] \.note\.GNU-stack ' <<< "$sections") || fail "no .note.GNU-stack"
flags=$(awk '{ for (i = 1; i <= NF; i++) if ($i == "PROGBITS") { print $(i + 5); exit } }' <<< "$stack")
[[ $flags =~ ^[0-9]+$ || $flags != *X* ]] || fail ".note.GNU-stack is executable ($stack)"

rm -f -- "$work/out.a"
"$AR" rcsD "$work/out.a" "$work/liblidarpose.o"
tmp_out=$(mktemp "$out_dir/.$(basename -- "$out").XXXXXX")
cp -- "$work/out.a" "$tmp_out"
chmod 644 -- "$tmp_out"
mv -f -- "$tmp_out" "$out"
tmp_out=
printf '%s: %d bytes, %d defined globals (all lidarpose_*), %d undefined\n' "$out" \
  "$(stat -c %s -- "$out")" "$(wc -l < "$work/keep.txt")" \
  "$("$NM" -u -- "$work/liblidarpose.o" | wc -l)"
