#!/usr/bin/env bash
# The accuracy-against-cost study (issue 7): runs cases/ci_settling_davis.toml
# over ladders of grid spacing, parcel count (three seeds each) and time step,
# compares each run's interface speeds with the polydisperse settling theory
# and writes docs/accuracy-vs-cost.md and docs/accuracy-vs-cost.png (see
# scripts/study.py). About 15–25 min on one core; finished runs are kept in
# OUTDIR and reused (delete it to rerun them).
#   scripts/study.sh [OUTDIR]      (default runs/study)
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:-runs/study}
mkdir -p "$out"
scripts/setup.sh
.venv/bin/python -c "import matplotlib" 2>/dev/null || .venv/bin/pip install -q "matplotlib==3.11.2"
export HDF5_USE_FILE_LOCKING=FALSE
cargo build --release --bin cpfd --example settling_theory
target=${CARGO_TARGET_DIR:-target}
# One thread per run: the cost columns compare like with like.
export RAYON_NUM_THREADS=1
.venv/bin/python scripts/study.py "$target/release/cpfd" "$target/release/examples/settling_theory" "$out" docs
