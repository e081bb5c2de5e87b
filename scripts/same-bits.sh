#!/usr/bin/env bash
# Checks that this checkout renders every scene in scenes/ bit for bit as another revision does,
# at every SIMD level this CPU runs, and across thread counts and crops.
#
#   scripts/same-bits.sh REV [WIDTH HEIGHT SPP]
#
# Builds REV in a temporary git worktree with its own target directory under
# target/same-bits/ (reused between runs), builds this checkout, renders each scene at
# WIDTH×HEIGHT (default 64×48) and SPP samples per pixel (default 16) with REV's binary at its
# default level, and with this checkout's binary at every level, at one and two threads, and as
# two crops merged. Every image must equal REV's bit for bit; the script prints each mismatch
# and exits non-zero if there is one. With BASE_BIN set to a refray binary built from REV, that
# binary is used and REV is not built again.
set -euo pipefail
cd "$(dirname "$0")/.."

rev=${1:?usage: scripts/same-bits.sh REV [WIDTH HEIGHT SPP]}
w=${2:-64}
h=${3:-48}
spp=${4:-16}

work=target/same-bits
mkdir -p "$work"
base_bin=${BASE_BIN:-}
if [[ -z "$base_bin" ]]; then
    base_src="$work/src-$rev"
    rm -rf "$base_src"
    git worktree prune
    git worktree add --quiet --detach "$base_src" "$rev"
    trap 'git worktree remove --force "$base_src" >/dev/null 2>&1 || true' EXIT
    echo "== building $rev (release)"
    cargo build --quiet --release --manifest-path "$base_src/Cargo.toml" --target-dir "$work/target"
    base_bin="$work/target/release/refray"
fi
echo "== building this checkout (release)"
cargo build --quiet --release
this_bin=target/release/refray
# The levels `--simd` accepts, as its help lists them ("- sse2: ...").
levels=$("$this_bin" render --help | awk '
    /^ *--simd/ { on = 1; next }
    on && /^ *--/ { on = 0 }
    on && /^ *- [a-z0-9]+:/ { sub(/^ *- /, ""); sub(/:.*/, ""); print }' | tr '\n' ' ')
[[ -n "$levels" ]] || { echo "no --simd levels found in render --help" >&2; exit 1; }

out="$work/out"
rm -rf "$out"
mkdir -p "$out"
fail=0
skipped=""
half=$((w / 2))
for scene in scenes/*.xml; do
    name=$(basename "$scene" .xml)
    args=(-q -D "width=$w" -D "height=$h" --spp "$spp")
    "$base_bin" render "$scene" "${args[@]}" -o "$out/$name.base.exr"
    for level in $levels; do
        if ! "$this_bin" render "$scene" "${args[@]}" --simd "$level" -o "$out/$name.$level.exr" 2>"$out/err"; then
            grep -q 'does not support' "$out/err" && { [[ " $skipped " == *" $level "* ]] || skipped+=" $level"; continue; }
            cat "$out/err"
            fail=1
            continue
        fi
        if ! "$this_bin" compare "$out/$name.$level.exr" "$out/$name.base.exr" --max-abs 0 >/dev/null 2>&1; then
            echo "DIFFERENT: $name at $level"
            fail=1
        fi
    done
    "$this_bin" render "$scene" "${args[@]}" --threads 1 -o "$out/$name.t1.exr"
    "$this_bin" render "$scene" "${args[@]}" --crop "0,0,$half,$h" -o "$out/$name.c0.exr"
    "$this_bin" render "$scene" "${args[@]}" --crop "$half,0,$((w - half)),$h" -o "$out/$name.c1.exr"
    "$this_bin" merge "$out/$name.c0.exr" "$out/$name.c1.exr" -o "$out/$name.crops.exr" >/dev/null 2>&1
    for v in t1 crops; do
        if ! "$this_bin" compare "$out/$name.$v.exr" "$out/$name.base.exr" --max-abs 0 >/dev/null 2>&1; then
            echo "DIFFERENT: $name ($v)"
            fail=1
        fi
    done
done
n=$(ls scenes/*.xml | wc -l)
if ((fail)); then
    echo "images: DIFFERENT from $rev (see above)"
    exit 1
fi
tested=" $levels"
for l in $skipped; do tested=${tested// $l / }; done
echo "images: all $n scenes bit-identical to $rev at levels:$tested(this CPU lacks:${skipped:- none}); 1 thread; 2 crops merged"
