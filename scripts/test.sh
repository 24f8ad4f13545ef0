#!/usr/bin/env bash
# Sets up the machine and runs every test: unit, case-file corpus, output,
# CLI and the verification tests (release mode), then opens a real run's
# output with meshio, pyvista and h5py.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
export HDF5_USE_FILE_LOCKING=FALSE
cargo build --release
cargo test --release --all-targets
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
./target/release/cpfd run cases/ci_settling_short.toml --out "$out/run" --quiet
.venv/bin/python tests/python/check_output.py "$out/run"
echo "output check: 1 passed, 0 failed"
