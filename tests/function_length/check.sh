#!/usr/bin/env bash
# No function in lidarpose-core over MAX_LINES physical lines (issue #31).
#
# Counts every `fn` with a body in core/src/**/*.rs from the line of its `fn` keyword (the
# signature's first line; attributes and doc comments above it are not counted) to the line
# of its closing brace, both included, comments and blank lines included. Nested functions
# are counted on their own and inside the function around them. Comments, string, byte-string,
# raw-string and char literals are blanked before braces are matched, so braces inside them
# do not count. Functions inside `#[cfg(test)]` modules count too (none are excluded).
# clippy's `too_many_lines` (core/clippy.toml) counts a body's code lines only; this is the
# stricter, physical measure.
#
# Usage: tests/function_length/check.sh [MAX_LINES]   (default 80; `LIST=1` prints every
# function's count, longest first).
set -euo pipefail
cd "$(dirname "$0")/../.."
max="${1:-80}"
python3 - "$max" core/src <<'PY'
import os
import re
import sys

max_lines = int(sys.argv[1])
root = sys.argv[2]


def blank(src):
    """The source with comments and literals replaced by spaces (newlines kept)."""
    out = []
    i, n = 0, len(src)
    depth = 0  # block-comment nesting
    while i < n:
        c = src[i]
        nxt = src[i + 1] if i + 1 < n else ""
        if depth:
            if c == "/" and nxt == "*":
                depth += 1
                out.append("  ")
                i += 2
            elif c == "*" and nxt == "/":
                depth -= 1
                out.append("  ")
                i += 2
            else:
                out.append("\n" if c == "\n" else " ")
                i += 1
            continue
        if c == "/" and nxt == "/":
            j = src.find("\n", i)
            j = n if j < 0 else j
            out.append(" " * (j - i))
            i = j
            continue
        if c == "/" and nxt == "*":
            depth = 1
            out.append("  ")
            i += 2
            continue
        # Raw strings: r"..", r#".."#, br#".."#.
        m = re.match(r'b?r(#*)"', src[i:i + 260])
        if m and (i == 0 or not (src[i - 1].isalnum() or src[i - 1] == "_")):
            end = '"' + m.group(1)
            j = src.find(end, i + m.end())
            j = n if j < 0 else j + len(end)
            out.append("".join("\n" if ch == "\n" else " " for ch in src[i:j]))
            i = j
            continue
        if c == '"' or (c == "b" and nxt == '"' and (i == 0 or not (src[i - 1].isalnum() or src[i - 1] == "_"))):
            j = i + (2 if c == "b" else 1)
            while j < n and src[j] != '"':
                j += 2 if src[j] == "\\" else 1
            j = min(j + 1, n)
            out.append("".join("\n" if ch == "\n" else " " for ch in src[i:j]))
            i = j
            continue
        if c == "'":
            # A char literal ('x', '\n', '\u{..}', '{'), or a lifetime ('a).
            m = re.match(r"'(\\u\{[0-9a-fA-F]*\}|\\.|[^\\'\n])'", src[i:i + 12])
            if m:
                out.append(" " * m.end())
                i += m.end()
                continue
        out.append(c)
        i += 1
    return "".join(out)


def functions(path):
    with open(path, encoding="utf-8") as f:
        src = f.read()
    code = blank(src)
    line_of = []  # offset -> line number, via a running count
    starts = [0]
    for k, ch in enumerate(code):
        if ch == "\n":
            starts.append(k + 1)

    def line(off):
        lo, hi = 0, len(starts) - 1
        while lo < hi:
            mid = (lo + hi + 1) // 2
            if starts[mid] <= off:
                lo = mid
            else:
                hi = mid - 1
        return lo + 1

    for m in re.finditer(r"\bfn\s+([A-Za-z_][A-Za-z0-9_]*)", code):
        # The body's opening brace: the first `{` outside (), [] and <> nesting, unless a `;`
        # (a declaration without a body) comes first.
        k = m.end()
        nest = 0
        body = None
        while k < len(code):
            ch = code[k]
            if ch in "([":
                nest += 1
            elif ch in ")]":
                nest -= 1
            elif ch == ";" and nest == 0:
                break
            elif ch == "{" and nest == 0:
                body = k
                break
            k += 1
        if body is None:
            continue
        depth = 0
        k = body
        while k < len(code):
            ch = code[k]
            if ch == "{":
                depth += 1
            elif ch == "}":
                depth -= 1
                if depth == 0:
                    break
            k += 1
        first, last = line(m.start()), line(k)
        yield m.group(1), first, last - first + 1


found = []
for dirpath, _, files in os.walk(root):
    for name in sorted(files):
        if name.endswith(".rs"):
            path = os.path.join(dirpath, name)
            for fn, first, count in functions(path):
                found.append((count, path, first, fn))
found.sort(key=lambda r: (-r[0], r[1], r[2]))
if os.environ.get("LIST"):
    for count, path, first, fn in found:
        print(f"{count:5d}  {path}:{first}  fn {fn}")
long = [r for r in found if r[0] > max_lines]
if long:
    print(f"function_length: FAIL: {len(long)} function(s) in {root} over {max_lines} lines:")
    for count, path, first, fn in long:
        print(f"  {path}:{first}: fn {fn}: {count} lines")
    sys.exit(1)
longest = found[0] if found else None
print(
    f"function_length: ok: {len(found)} functions in {root}, none over {max_lines} lines"
    + (f" (longest: fn {longest[3]}, {longest[1]}:{longest[2]}, {longest[0]} lines)" if longest else "")
)
PY
