#!/usr/bin/env bash
# Installs what the project needs on a fresh Debian 12 or 13 machine; a second call is fast.
#   1. Debian packages (dolfinx, gmsh, h5py, venv, pip, OpenBLAS, OSMesa), with sudo when not root
#   2. a virtual environment .venv from /usr/bin/python3 with --system-site-packages
#   3. pip install -e .[test,render]  (numpy bounds in pyproject.toml keep Debian's petsc4py working;
#      h5py is never pip-installed: PyPI's wheel breaks once dolfinx is imported)
set -euo pipefail
cd "$(dirname "$0")/.."

packages=(python3-dolfinx python3-gmsh python3-h5py python3-venv python3-pip libopenblas0-pthread libosmesa6)
missing=()
for p in "${packages[@]}"; do
  dpkg -s "$p" >/dev/null 2>&1 || missing+=("$p")
done
if ((${#missing[@]})); then
  echo "setup: installing Debian packages: ${missing[*]}"
  sudo=""
  [[ $(id -u) == 0 ]] || sudo="sudo"
  export DEBIAN_FRONTEND=noninteractive
  $sudo apt-get update -qq
  $sudo apt-get install -y -q --no-install-recommends "${missing[@]}"
fi

if [[ ! -x .venv/bin/python ]]; then
  echo "setup: creating .venv from /usr/bin/python3 (--system-site-packages)"
  /usr/bin/python3 -m venv --system-site-packages .venv
fi
.venv/bin/python -m pip install -q --disable-pip-version-check -e ".[test,render]"
# Guard: h5py must be Debian's (dist-packages), not a PyPI wheel.
.venv/bin/python - <<'PY'
import h5py, sys
if "dist-packages" not in h5py.__file__:
    sys.exit(f"setup: h5py comes from {h5py.__file__}; uninstall it from the venv (pip uninstall h5py): "
             "PyPI's wheel breaks once dolfinx is imported")
PY
echo "setup: ready (.venv)"
