#!/usr/bin/env bash
# Idempotent set-up for a fresh Debian machine: system SUNDIALS, a virtual environment in .venv,
# and hmfreduced installed (editable) with its test extras.
#
# scikits.odes must match the SUNDIALS it is compiled against: 2.7.0 builds against SUNDIALS 6.x
# (Debian 12 ships 6.4.1), 3.x needs SUNDIALS 7. We read the installed SUNDIALS major version and
# pin accordingly; pyproject.toml itself only asks for scikits-odes>=2.7 so a SUNDIALS 7 user can
# `pip install .` with a current scikits.odes.
set -euo pipefail
cd "$(dirname "$0")/.."

PY=${PYTHON:-python3}
VENV=.venv
STAMP=$VENV/.hmfreduced-setup-stamp

sundials_header() {
    for d in ${SUNDIALS_INST:+$SUNDIALS_INST/include} /usr/include /usr/local/include; do
        [ -f "$d/sundials/sundials_config.h" ] && { echo "$d/sundials/sundials_config.h"; return 0; }
    done
    return 1
}

if ! hdr=$(sundials_header); then
    if command -v apt-get >/dev/null 2>&1; then
        echo "setup: installing libsundials-dev (SUNDIALS) with apt-get" >&2
        apt-get update -qq
        DEBIAN_FRONTEND=noninteractive apt-get install -y -qq libsundials-dev >/dev/null
        hdr=$(sundials_header)
    else
        echo "setup: SUNDIALS headers not found and no apt-get; install SUNDIALS 6 or 7 and set SUNDIALS_INST" >&2
        exit 1
    fi
fi
major=$(sed -n 's/^#define SUNDIALS_VERSION_MAJOR \([0-9]*\).*/\1/p' "$hdr")
case "$major" in
    6) odes_pin="scikits-odes==2.7.0" ;;
    7) odes_pin="scikits-odes>=3.1" ;;
    *) echo "setup: unsupported SUNDIALS major version '$major' in $hdr (need 6 or 7)" >&2; exit 1 ;;
esac

[ -x "$VENV/bin/python" ] || "$PY" -m venv "$VENV"

# Reinstall only when the inputs of the installation change.
want=$( (cat pyproject.toml tools/setup.sh; echo "$odes_pin") | sha256sum | cut -d' ' -f1)
if [ -f "$STAMP" ] && [ "$(cat "$STAMP")" = "$want" ] && "$VENV/bin/python" -c "import hmfreduced, scikits.odes" 2>/dev/null; then
    exit 0
fi
echo "setup: installing hmfreduced into $VENV (SUNDIALS $major -> $odes_pin; the first build of scikits.odes takes ~2 min)" >&2
"$VENV/bin/python" -m pip install -q --upgrade pip
"$VENV/bin/python" -m pip install -q "$odes_pin" -e ".[test]"
"$VENV/bin/python" -c "from scikits.odes import ode" 
echo "$want" > "$STAMP"
