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

echo "== the validation-only mutations (their names are the suite's)"
cargo clippy --lib --features mutations -- -D warnings
cargo test --features mutations --lib methods::

echo "== validation modules: no import cycle"
.venv/bin/python validation/check_imports.py >/dev/null

echo "== Mitsuba 3 validation (${mode[*]})"
cargo build --release --features embree
.venv/bin/python validation/validate.py "${mode[@]}"
