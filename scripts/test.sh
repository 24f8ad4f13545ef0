#!/usr/bin/env bash
# Sets up the machine and runs every test: unit, case-file corpus, output,
# CLI and the verification tests (release mode), the comparison crate's tests
# (external/compare, which run MPPICFoam and LIGGGHTS for a few steps), then
# opens a real run's output with meshio, pyvista and h5py and runs the
# CI-sized external settling runs (scripts/run-external-ci.sh).
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
scripts/install-external.sh
export HDF5_USE_FILE_LOCKING=FALSE
cargo build --release
cargo test --release --workspace --all-targets
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
./target/release/cpfd run cases/ci_settling_short.toml --out "$out/run" --quiet
.venv/bin/python tests/python/check_output.py "$out/run"
echo "output check: 1 passed, 0 failed"
scripts/run-external-ci.sh "$out/external"
