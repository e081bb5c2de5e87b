#!/usr/bin/env bash
# Prepare this machine for refray's validation against Mitsuba 3 (Debian 12, run as root).
#
# Idempotent: installs only what is missing, so a second run takes about a second.
#   - libllvm19 (Debian 12 updates): Mitsuba's llvm_ad_rgb variant needs an LLVM newer than
#     Debian's default 15, and is pointed at it with DRJIT_LIBLLVM_PATH.
#   - a Python virtual environment at <repo>/.venv with validation/requirements.txt installed;
#     a stamp file holding the requirements' hash skips pip when nothing changed.
# Afterwards:  .venv/bin/python validation/validate.py --quick  (it sets DRJIT_LIBLLVM_PATH itself).
set -euo pipefail

repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
venv="$repo/.venv"
requirements="$repo/validation/requirements.txt"
stamp="$venv/.requirements.sha256"
libllvm=/usr/lib/x86_64-linux-gnu/libLLVM.so.19.1

apt_updated=0
apt_install() {
    if [ "$apt_updated" = 0 ]; then
        apt-get update
        apt_updated=1
    fi
    DEBIAN_FRONTEND=noninteractive apt-get install -y "$@"
}

# LLVM 19 for Dr.Jit's LLVM backend.
if [ ! -e "$libllvm" ]; then
    apt_install libllvm19
fi

# A Python 3 that can make virtual environments (Debian splits venv/ensurepip out).
python="$(command -v python3 || true)"
if [ -z "$python" ]; then
    apt_install python3 python3-venv
    python="$(command -v python3)"
fi
if [ ! -x "$venv/bin/python" ]; then
    if ! "$python" -c 'import venv, ensurepip' 2>/dev/null; then
        apt_install python3-venv
    fi
    "$python" -m venv "$venv"
fi

# Python packages, skipped when the stamp matches the requirements.
want="$(sha256sum "$requirements" | cut -d' ' -f1)"
have="$(cat "$stamp" 2>/dev/null || true)"
if [ "$want" != "$have" ]; then
    "$venv/bin/python" -m pip install --quiet --disable-pip-version-check -r "$requirements"
    echo "$want" > "$stamp"
fi

DRJIT_LIBLLVM_PATH="$libllvm" "$venv/bin/python" - <<'PY'
import mitsuba as mi
mi.set_variant("llvm_ad_rgb")
print("validation environment ready: mitsuba", mi.__version__, "variant", mi.variant())
PY
