#!/usr/bin/env bash
# Sets up everything `make demo` / `make test` need, and is quick when nothing changed:
#   1. Debian packages (installed when run as root, otherwise printed);
#   2. a virtual environment built from requirements.lock, cached under a key of the lock's hash,
#      with .venv in the repo root a symlink to it;
#   3. the `dexbev` library installed editable from this checkout.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"

# --- 1. Debian packages -----------------------------------------------------------------------
debs=(libusb-1.0-0 libegl1 libgl1-mesa-dri libosmesa6 ffmpeg)
# `bootstrap.sh slow` adds what the slow tests use: Chromium for the UI test, PostgreSQL for the instance test.
if [ "${1:-}" = slow ]; then debs+=(chromium postgresql); fi
missing=()
if command -v dpkg-query >/dev/null 2>&1; then
  for p in "${debs[@]}"; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
  done
fi
if [ ${#missing[@]} -gt 0 ]; then
  if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then
    echo "bootstrap: installing Debian packages: ${missing[*]}"
    export DEBIAN_FRONTEND=noninteractive
    apt-get update -qq
    apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
  else
    echo "bootstrap: please install these Debian packages first: sudo apt-get install ${missing[*]}" >&2
  fi
fi

# --- 2. locked virtual environment ------------------------------------------------------------
python_bin="${DEXBEV_PYTHON:-python3.11}"
command -v "$python_bin" >/dev/null || { echo "bootstrap: $python_bin not found (DexBEV needs Python 3.11)" >&2; exit 1; }
lock_hash="$(cat requirements.lock | sha256sum | cut -c1-16)"
cache="${DEXBEV_VENV_CACHE:-$HOME/.cache/dexbev/venvs}"
venv="$cache/py311-$lock_hash"
if [ ! -f "$venv/.dexbev-complete" ]; then
  # A half-built venv (crash, Ctrl-C) has no marker: rebuild it from scratch.
  rm -rf "$venv"
  mkdir -p "$cache"
  echo "bootstrap: building the locked environment in $venv (first run: several minutes, ~11 GB)"
  "$python_bin" -m venv "$venv"
  "$venv/bin/python" -m pip install -q --upgrade "pip==25.3"
  "$venv/bin/python" -m pip install -q -r requirements.lock
  "$venv/bin/python" -m pip check
  touch "$venv/.dexbev-complete"
fi
if [ -e .venv ] && [ ! -L .venv ]; then
  echo "bootstrap: .venv exists and is not a symlink; using it as it is" >&2
  venv="$root/.venv"
elif [ "$(readlink .venv 2>/dev/null)" != "$venv" ]; then
  ln -sfn "$venv" .venv
fi

# --- 3. the library, editable from this checkout ----------------------------------------------
# The cached venv may serve several checkouts; point it at this one when it points elsewhere.
# (Run from / so that the checkout itself is not on sys.path.)
here="$(cd / && "$root/.venv/bin/python" -c 'import dexbev, pathlib; print(pathlib.Path(dexbev.__file__).resolve().parents[1])' 2>/dev/null || true)"
if [ "$here" != "$root" ]; then
  .venv/bin/python -m pip install -q --no-deps --no-build-isolation -e . >/dev/null
fi
