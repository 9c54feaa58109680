#!/usr/bin/env bash
# Creates (once) and activates the project's Python 3.12 environment, then installs this checkout into it.
#
# Sourced by scripts/test.sh and scripts/main.sh. The environment lives outside the checkout, in
# ${IRIS_VENV:-~/.cache/lerobot-iris/venv-<hash of constraints.txt>}, so that a second run, or a fresh clone of the
# same revision (CI), reuses the ~6 GB of dependencies instead of reinstalling them. A changed constraints.txt gives
# a new environment. Dependencies are pinned by constraints.txt (the versions the project was tested with).
set -euo pipefail

IRIS_ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"

find_python312() {
  local candidate
  # A python3.12 on PATH may be a pyenv shim that fails unless pyenv selects 3.12: try it, don't trust it.
  if candidate="$(command -v python3.12 2>/dev/null)" && "$candidate" -c 'import sys' >/dev/null 2>&1; then
    echo "$candidate"; return 0
  fi
  local roots=()
  command -v pyenv >/dev/null 2>&1 && roots+=("$(pyenv root)")
  roots+=("${PYENV_ROOT:-$HOME/.pyenv}")
  for root in "${roots[@]}"; do
    candidate="$(ls -d "$root"/versions/3.12.*/bin/python3.12 2>/dev/null | sort -V | tail -n 1 || true)"
    if [[ -n "$candidate" ]] && "$candidate" -c 'import sys' >/dev/null 2>&1; then
      echo "$candidate"; return 0
    fi
  done
  return 1
}

constraints_hash="$(sha256sum "$IRIS_ROOT/constraints.txt" | cut -c1-12)"
IRIS_VENV="${IRIS_VENV:-$HOME/.cache/lerobot-iris/venv-$constraints_hash}"
marker="$IRIS_VENV/.iris-dependencies-$constraints_hash"

if [[ ! -f "$marker" ]]; then
  if ! PYTHON312="$(find_python312)"; then
    echo "error: Python 3.12 not found (looked for a working python3.12 on PATH and in pyenv's versions/3.12.*)." >&2
    echo "       LeRobot 0.6 needs Python >= 3.12; install it (e.g. 'pyenv install 3.12') and rerun." >&2
    exit 1
  fi
  echo "[env] creating $IRIS_VENV with $PYTHON312 (first run: downloads ~4 GB, takes several minutes)" >&2
  rm -rf "$IRIS_VENV"
  mkdir -p "$(dirname "$IRIS_VENV")"
  "$PYTHON312" -m venv "$IRIS_VENV"
  "$IRIS_VENV/bin/python" -m pip install --quiet --upgrade pip
  "$IRIS_VENV/bin/python" -m pip install --quiet -c "$IRIS_ROOT/constraints.txt" -e "$IRIS_ROOT[test]"
  touch "$marker"
else
  # Dependencies are in place; (re)point the editable install at this checkout, which may be a new clone.
  if ! "$IRIS_VENV/bin/python" -m pip install --quiet --no-deps --no-build-isolation -e "$IRIS_ROOT" \
      >"$IRIS_VENV/last-editable-install.log" 2>&1; then
    cat "$IRIS_VENV/last-editable-install.log" >&2
    exit 1
  fi
fi

export PATH="$IRIS_VENV/bin:$PATH"
export VIRTUAL_ENV="$IRIS_VENV"
# Offline by design: nothing may come from the Hugging Face Hub; MuJoCo renders headless through EGL (Mesa).
export HF_HUB_OFFLINE="${HF_HUB_OFFLINE:-1}"
export MUJOCO_GL="${MUJOCO_GL:-egl}"
export PYOPENGL_PLATFORM="${PYOPENGL_PLATFORM:-egl}"
