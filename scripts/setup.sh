#!/usr/bin/env bash
# Installs what cpfd and its tests need on a fresh Debian machine that has the
# Rust toolchain: the HDF5 C library (for results.h5) and a Python venv with
# meshio, pyvista and h5py (for the output check). Idempotent.
set -euo pipefail
cd "$(dirname "$0")/.."
need_apt=()
dpkg -s libhdf5-dev >/dev/null 2>&1 || need_apt+=(libhdf5-dev)
dpkg -s pkg-config >/dev/null 2>&1 || need_apt+=(pkg-config)
dpkg -s python3-venv >/dev/null 2>&1 || python3 -m venv --help >/dev/null 2>&1 || need_apt+=(python3-venv)
if [ ${#need_apt[@]} -gt 0 ]; then
    SUDO=""
    [ "$(id -u)" -eq 0 ] || SUDO="sudo"
    $SUDO apt-get update -qq
    DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${need_apt[@]}"
fi
if [ ! -x .venv/bin/python ] || ! .venv/bin/python -c "import meshio, pyvista, h5py, numpy" 2>/dev/null; then
    python3 -m venv .venv
    .venv/bin/pip install -q --upgrade pip
    .venv/bin/pip install -q "meshio==5.3.5" "pyvista==0.49.3" "h5py==3.16.0" "numpy==2.4.6"
fi
