#!/usr/bin/env bash
# Set up softdrone in a virtual environment (.venv by default).
#   scripts/setup.sh          runtime install (for `make demo`)
#   scripts/setup.sh dev      + test dependencies and the headless browser for the labelling-page tests
# Idempotent: re-running only installs what is missing.
set -euo pipefail
cd "$(dirname "$0")/.."
VENV=${VENV:-.venv}
MODE=${1:-runtime}
PY=${PYTHON:-python3}

need_apt=()
if ! ldconfig -p 2>/dev/null | grep -q 'libusb-1.0.so.0'; then need_apt+=(libusb-1.0-0); fi   # open3d needs it
if [ "$MODE" = dev ] && ! command -v chromium >/dev/null 2>&1; then need_apt+=(chromium chromium-driver); fi
if [ ${#need_apt[@]} -gt 0 ]; then
  if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then
    echo "setup: installing system packages: ${need_apt[*]}"
    apt-get install -y -q "${need_apt[@]}" >/dev/null 2>&1 || { apt-get update -q >/dev/null && apt-get install -y -q "${need_apt[@]}" >/dev/null; }
  else
    echo "setup: please install the system packages: ${need_apt[*]} (e.g. sudo apt-get install ${need_apt[*]})" >&2
    case " ${need_apt[*]} " in *" libusb-1.0-0 "*) exit 1;; esac
  fi
fi

if [ ! -x "$VENV/bin/python" ]; then
  echo "setup: creating $VENV"
  "$PY" -m venv "$VENV"
  "$VENV/bin/python" -m pip install -q --upgrade pip
fi
# pip's notes about this machine's local package mirrors are noise to a user: filter them out.
# setuptools' editable-install banner (about same-named folders) is noise too: pytest is configured for it.
pip_install() { "$VENV/bin/python" -m pip install -q --disable-pip-version-check "$@" 2>&1 >/dev/null \
  | awk '/BuildBackendWarning|^ *!!|\*\*\*\*\*\*\*\*\*\*|Please be careful|name as your package|with strategy, WheelFile|^ *$/ {next} /is ignored: it is neither/ {next} {print}' >&2
  return "${PIPESTATUS[0]}"; }
PIP=(pip_install)

# torch: take the CPU build when no torch is present (an unpinned torch resolves to a multi-GB CUDA build).
if ! "$VENV/bin/python" -c 'import torch' >/dev/null 2>&1; then
  echo "setup: installing torch (CPU build)"
  "${PIP[@]}" "torch==2.13.0" 2>/dev/null || "${PIP[@]}" torch --index-url https://download.pytorch.org/whl/cpu
fi

stamp="$VENV/.softdrone-$MODE"
if [ ! -f "$stamp" ] || [ pyproject.toml -nt "$stamp" ]; then
  echo "setup: installing softdrone ($MODE)"
  if [ "$MODE" = dev ]; then "${PIP[@]}" -e '.[dev]'; else "${PIP[@]}" -e .; fi
  touch "$stamp"
fi
echo "setup: ready ($VENV)"
