#!/usr/bin/env bash
# The accuracy-against-cost study (issue 7): runs cases/ci_settling_davis.toml
# over ladders of grid spacing, parcel count (three seeds each) and time step,
# compares each run's interface speeds with the polydisperse settling theory;
# then cases/ci_hopper_sand.toml (to 0.55 s) over three grid spacings, four
# parcel counts (three seeds at the case's) and three time steps, its
# discharge rate against Beverloo's and against the finest grid's; and
# writes docs/accuracy-vs-cost.md, docs/accuracy-vs-cost.png and
# docs/accuracy-vs-cost-hopper.png (see scripts/study.py). About 1–1.5 h on
# one core (the hopper ≈ 45–60 min of it); finished runs are kept in OUTDIR
# and reused (delete it to rerun them).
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
