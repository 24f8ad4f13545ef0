#!/usr/bin/env bash
# Runs the full Davis case (cases/settling_davis.toml) with each hindrance
# law of the paper's Table 1, computes the polydisperse theory of the same
# case for each, prints the fitted interface speeds of run and theory, and
# draws docs/validation/sedimentation_fronts.png (fronts vs time, runs and
# theory lines, the counterpart of the paper's Fig. 3) and
# docs/validation/sedimentation_parcels.png (the three regions).
#   scripts/validate-sedimentation.sh [OUTDIR]      (default runs/validation-sedimentation)
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:-runs/validation-sedimentation}
mkdir -p "$out"
scripts/setup.sh
.venv/bin/python -c "import matplotlib" 2>/dev/null || .venv/bin/pip install -q "matplotlib==3.11.2"
export HDF5_USE_FILE_LOCKING=FALSE
cargo build --release --bin cpfd --example settling_theory
for h in gidaspow_ettehadieh richardson_zaki barnea_mizrahi; do
    case_file="$out/settling_davis_$h.toml"
    sed -e "s/^hindrance = .*/hindrance = \"$h\"/" -e "0,/^name = .*/s//name = \"settling_davis_$h\"/" \
        cases/settling_davis.toml > "$case_file"
    if [ ! -f "$out/$h/summary.json" ]; then
        rm -rf "$out/$h"
        /usr/bin/time -f "$h: %e s wall" ./target/release/cpfd run "$case_file" --out "$out/$h" --quiet
    fi
    ./target/release/examples/settling_theory "$case_file" > "$out/theory_$h.csv"
    echo "== $h"
    ./target/release/examples/settling_theory "$case_file" --compare "$out/$h" | tee "$out/speeds_$h.txt"
done
.venv/bin/python scripts/plot_sedimentation.py "$out" docs/validation
