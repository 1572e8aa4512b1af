#!/usr/bin/env bash
# Sets up everything `make demo` / `make test` need, and is quick when nothing changed:
#   1. Debian packages (installed when run as root, otherwise printed);
#   2. the dependencies, built from requirements.lock into an environment cached under a key of the
#      lock's hash and shared by every checkout on the machine;
#   3. .venv, this checkout's own small environment over that cache, with `dexbev` installed editable
#      from this checkout (so two clones never import each other's code);
#   4. .venv-client, the robot side's environment (deploy/client-requirements.lock: openpi-client), cached
#      the same way.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"

# --- 1. Debian packages -----------------------------------------------------------------------
# redis-server: the Celery test's broker (tests/workflows/test_celery.py), started on loopback by the test.
debs=(libusb-1.0-0 libegl1 libgl1-mesa-dri libosmesa6 ffmpeg redis-server)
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

# --- 2. the locked dependencies, cached -------------------------------------------------------
# One environment per lock, shared by every checkout on the machine; it holds the dependencies only.
python_bin="${DEXBEV_PYTHON:-python3.11}"
command -v "$python_bin" >/dev/null || { echo "bootstrap: $python_bin not found (DexBEV needs Python 3.11)" >&2; exit 1; }
lock_hash="$(cat requirements.lock | sha256sum | cut -c1-16)"
cache="${DEXBEV_VENV_CACHE:-$HOME/.cache/dexbev/venvs}"
deps="$cache/py311-$lock_hash"
if [ ! -f "$deps/.dexbev-complete" ]; then
  # A half-built environment (crash, Ctrl-C) has no marker: rebuild it from scratch.
  rm -rf "$deps"
  mkdir -p "$cache"
  echo "bootstrap: building the locked environment in $deps (first run: several minutes, ~11 GB)"
  "$python_bin" -m venv "$deps"
  "$deps/bin/python" -m pip install -q --upgrade "pip==25.3"
  "$deps/bin/python" -m pip install -q -r requirements.lock
  "$deps/bin/python" -m pip check
  touch "$deps/.dexbev-complete"
fi
# Environments built by earlier bootstraps held one checkout's editable install: drop it, so that
# no checkout imports another's code through the shared environment.
if compgen -G "$deps/lib/python3.11/site-packages/dexbev-*.dist-info" >/dev/null; then
  "$deps/bin/python" -m pip uninstall -q -y dexbev
fi

# --- 3. this checkout's own environment -------------------------------------------------------
# .venv is a small venv of this checkout: the cached dependencies on its path (a .pth file), the
# console scripts pointed at its own interpreter, and `dexbev` installed editable from here.
venv="$root/.venv"
own=1
if [ -e .venv ] && [ ! -L .venv ] && [ ! -f .venv/.dexbev-deps ]; then
  echo "bootstrap: .venv exists and was not made by bootstrap; using it as it is" >&2
  own=0
fi
if [ -L .venv ]; then rm .venv; fi  # the old layout: a symlink to the shared environment
if [ "$own" = 1 ] && [ "$(cat .venv/.dexbev-deps 2>/dev/null)" != "$deps" ]; then
  rm -rf .venv
  # The marker says "ours, unfinished" until the end, so an interrupted build is redone, not kept.
  mkdir .venv && echo building > .venv/.dexbev-deps
  "$python_bin" -m venv --without-pip .venv
  site_packages="$venv/lib/python3.11/site-packages"
  echo "import site; site.addsitedir('$deps/lib/python3.11/site-packages')" > "$site_packages/_dexbev_deps.pth"
  for script in "$deps"/bin/*; do
    name="$(basename "$script")"
    case "$name" in python*|activate*|Activate*) continue ;; esac
    if [ "$(head -c 2 "$script")" = "#!" ]; then  # pip's launcher: its interpreter is named in the first lines
      sed "1,3s|$deps/bin/python|$venv/bin/python|" "$script" > ".venv/bin/$name"
      chmod +x ".venv/bin/$name"
    else
      ln -sfn "$script" ".venv/bin/$name"  # a compiled tool (ruff), which needs no interpreter
    fi
  done
  echo "$deps" > .venv/.dexbev-deps
fi
# (Run from / so that the checkout itself is not on sys.path.)
here="$(cd / && "$venv/bin/python" -c 'import dexbev, pathlib; print(pathlib.Path(dexbev.__file__).resolve().parents[1])' 2>/dev/null || true)"
if [ "$here" != "$root" ]; then
  .venv/bin/python -m pip install -q --no-deps --no-build-isolation -e . >/dev/null
fi

# --- 4. the robot side's environment (openpi-client, numpy < 2), cached ---------------------------
client_hash="$(cat deploy/client-requirements.lock | sha256sum | cut -c1-16)"
client="$cache/client-py311-$client_hash"
if [ ! -f "$client/.dexbev-complete" ]; then
  rm -rf "$client"
  echo "bootstrap: building the robot-side client environment in $client"
  "$python_bin" -m venv "$client"
  "$client/bin/python" -m pip install -q --upgrade "pip==25.3"
  "$client/bin/python" -m pip install -q -r deploy/client-requirements.lock
  "$client/bin/python" -m pip check
  touch "$client/.dexbev-complete"
fi
ln -sfn "$client" .venv-client
