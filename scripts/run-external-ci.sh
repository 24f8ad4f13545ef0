#!/usr/bin/env bash
# The CI-sized external runs: cases/ci_settling_short.toml in MPPICFoam, in
# multiphaseEulerFoam and in LIGGGHTS (1910 particles, E softened to 1 MPa),
# each well under 3 minutes on one core. Checks that each wrote run.json with exit code 0 and
# a profiles.csv. OUT defaults to a temporary folder.
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
out="${1:-$(mktemp -d)}"
"$here/run-mppic-settling.sh" "$here/../cases/ci_settling_short.toml" "$out/mppic"
"$here/run-twofluid-settling.sh" "$here/../cases/ci_settling_short.toml" "$out/two-fluid"
"$here/run-liggghts-settling.sh" "$here/../cases/ci_settling_short.toml" "$out/liggghts" --particles 1000 --youngs 1e6
for code in mppic two-fluid liggghts; do
    grep -q '"exit_code": 0' "$out/$code/run.json"
    rows=$(($(wc -l < "$out/$code/profiles.csv") - 1))
    [ "$rows" -gt 0 ] || { echo "$code: empty profiles.csv" >&2; exit 1; }
    echo "external $code: $(grep wall_time_s "$out/$code/run.json" | tr -d ' ,')"
done
echo "external: 3 passed, 0 failed"
