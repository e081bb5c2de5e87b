#!/usr/bin/env bash
# Runs all of refray's tests. On a fresh Debian 12 machine with Rust it first installs what is
# missing (Embree 3 for the cross-checks; LLVM 19 and a Python venv with Mitsuba 3 for the
# validation), so a second run only tests.
#
#   scripts/test.sh           formatting, clippy, the tests without and with Embree, Mitsuba
#                             validation at the quick resolution with the mutation suite
#   scripts/test.sh --full    the same with the full-resolution validation
set -euo pipefail
cd "$(dirname "$0")/.."

mode=(--quick --mutations)
[[ "${1:-}" == "--full" ]] && mode=(--full)

missing=()
dpkg -s libembree-dev >/dev/null 2>&1 || missing+=(libembree-dev)
# GNU parallel: tests/farm_recipe.rs runs the README's tile recipe with it.
dpkg -s parallel >/dev/null 2>&1 || missing+=(parallel)
if ((${#missing[@]})); then
    echo "== installing ${missing[*]}"
    apt-get update -q
    DEBIAN_FRONTEND=noninteractive apt-get install -y -q "${missing[@]}"
fi
if command -v rustup >/dev/null 2>&1; then
    installed=$(rustup component list --installed)
    for c in rustfmt clippy; do
        grep -q "^$c" <<<"$installed" || rustup component add "$c"
    done
fi
bash scripts/setup-validation.sh

echo "== cargo fmt --check"
cargo fmt --check

echo "== cargo clippy (all targets, with Embree)"
cargo clippy --all-targets --features embree -- -D warnings

echo "== cargo test (without Embree)"
cargo test

echo "== cargo test (with Embree)"
cargo test --features embree

# The property suite and the image bit tests once per SIMD level of the packet kernels, each
# run forced to its level by REFRAY_SIMD (child processes included), so that every level is
# tested on every CPU that has it, not only the best one (the runs above). In release: these
# are the tests that trace many rays.
per_level_tests=(--lib --test bvh --test simd_levels --test analytic --test tiles
    --test intersection --test far_world --test watertight --test embree_crosscheck
    --test embree_images)
# The levels this CPU has, by the features `refray::simd::Level::is_available` asks for.
cpu_flags=$(grep -m1 '^flags' /proc/cpuinfo 2>/dev/null || true)
has_flags() {
    [[ $(uname -m) == x86_64 ]] || return 1
    local f
    for f in "$@"; do
        grep -qw "$f" <<<"$cpu_flags" || return 1
    done
}
for level in portable sse2 avx2 avx512; do
    case $level in
    portable) available=true ;;
    sse2) has_flags sse2 && available=true || available=false ;;
    avx2) has_flags avx2 && available=true || available=false ;;
    avx512) has_flags avx512f avx512vl avx512bw avx512dq && available=true || available=false ;;
    esac
    if $available; then
        echo "== SIMD level $level: the property suite and image bit tests (release, with Embree)"
        REFRAY_SIMD=$level cargo test --release --features embree "${per_level_tests[@]}"
    else
        echo "== SIMD level $level: skipped, this CPU does not have it"
    fi
done

echo "== the validation-only mutations (their names are the suite's)"
cargo clippy --lib --features mutations -- -D warnings
cargo test --features mutations --lib methods::

echo "== validation modules: no import cycle"
.venv/bin/python validation/check_imports.py >/dev/null

echo "== Mitsuba 3 validation (${mode[*]})"
cargo build --release --features embree
.venv/bin/python validation/validate.py "${mode[@]}"
