#!/usr/bin/env bash
# Render speed of this checkout against another revision, measured side by side in one run.
#
#   scripts/bench-against.sh REV [RUNS] [SCENE] [-- RENDER ARGS...]
#
# Builds REV (a commit, tag or branch) in a temporary git worktree with its own target directory
# under target/bench-against/, builds this checkout, then renders SCENE (default: the seed room
# at its own 960×640, 16 spp) RUNS times (default 5) with each binary, alternating, and prints the
# median pixel-loop time (`render_seconds` of the sidecar), Mrays/s and the ratio. The images of
# both builds are compared bit for bit as well: a speed-up that changes pixels is reported.
# On a shared machine, read the ratio, not the absolute times. With BASE_BIN set to a refray
# binary built from REV, that binary is used and REV is not built again.
set -euo pipefail
cd "$(dirname "$0")/.."

rev=${1:?usage: scripts/bench-against.sh REV [RUNS] [SCENE] [-- RENDER ARGS...]}
runs=${2:-5}
scene=${3:-scenes/seed-room.xml}
shift $(($# < 3 ? $# : 3))
[[ "${1:-}" == "--" ]] && shift
extra=("$@")

work=target/bench-against
mkdir -p "$work"
base_bin=${BASE_BIN:-}
if [[ -z "$base_bin" ]]; then
    base_src="$work/src-$rev"
    rm -rf "$base_src"
    git worktree add --quiet --detach "$base_src" "$rev"
    trap 'git worktree remove --force "$base_src" >/dev/null 2>&1 || true' EXIT
    echo "== building $rev (release)"
    cargo build --quiet --release --manifest-path "$base_src/Cargo.toml" --target-dir "$work/target"
    base_bin="$work/target/release/refray"
fi
echo "== building this checkout (release)"
cargo build --quiet --release
this_bin=target/release/refray

median() { sort -g | awk '{a[NR]=$1} END {print (NR % 2) ? a[(NR+1)/2] : (a[NR/2] + a[NR/2+1]) / 2}'; }
field() { # field FILE.json KEY: a number from the sidecar's stats
    grep -o "\"$2\": *[0-9.e+-]*" "$1" | head -1 | sed 's/.*: *//'
}

out="$work/out"
mkdir -p "$out"
: >"$out/base.times"; : >"$out/this.times"; : >"$out/base.mrays"; : >"$out/this.mrays"
for ((i = 1; i <= runs; i++)); do
    for who in base this; do
        bin=$base_bin; [[ $who == this ]] && bin=$this_bin
        "$bin" render "$scene" -q "${extra[@]}" -o "$out/$who.exr"
        field "$out/$who.json" render_seconds >>"$out/$who.times"
        field "$out/$who.json" mrays_per_second >>"$out/$who.mrays"
    done
done

tb=$(median <"$out/base.times"); tt=$(median <"$out/this.times")
mb=$(median <"$out/base.mrays"); mt=$(median <"$out/this.mrays")
echo "scene $scene, $runs runs each, load average $(cut -d' ' -f1-3 /proc/loadavg), $(nproc) cores"
printf '%-10s %12s %10s\n' build "median s" "Mrays/s"
printf '%-10s %12.3f %10.2f\n' "$rev" "$tb" "$mb" this "$tt" "$mt"
awk -v b="$tb" -v t="$tt" 'BEGIN { printf "speed ratio (this / %s): %.3f\n", "base", b / t }'
if "$this_bin" compare "$out/this.exr" "$out/base.exr" --max-abs 0 >/dev/null 2>&1; then
    echo "images: bit-identical"
else
    echo "images: DIFFERENT (refray compare $out/this.exr $out/base.exr)"
fi
