#!/usr/bin/env bash
# The CI-sized external runs: cases/ci_settling_short.toml in MPPICFoam, in
# multiphaseEulerFoam and in LIGGGHTS (1910 particles, E softened to 1 MPa),
# each well under 3 minutes on one core. Checks that each wrote run.json with exit code 0 and
# a profiles.csv. Then the CI-sized hopper (cases/ci_hopper_sand.toml) in
# LIGGGHTS (coarse-grain 3, E 1 MPa, the fill below 3 cm, to 0.45 s) and in
# MPPICFoam (to 0.45 s) and in twoPhaseEulerFoam (to 0.45 s, ≈ 2 min on one
# core; its rate is tabled, not checked), and their discharge rates against Beverloo
# (external/compare/specs/ci_hopper_sand_external_ci.toml; exits non-zero
# when one is outside its tolerance). OUT defaults to a temporary folder.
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
"$here/run-liggghts-hopper.sh" "$here/../cases/ci_hopper_sand.toml" "$out/liggghts-hopper" --youngs 1e6 --fill-top 0.03 --end 0.45
"$here/run-mppic-hopper.sh" "$here/../cases/ci_hopper_sand.toml" "$out/mppic-hopper" --end 0.45
"$here/run-twofluid-hopper.sh" "$here/../cases/ci_hopper_sand.toml" "$out/two-phase-hopper" --end 0.45
for code in liggghts-hopper mppic-hopper two-phase-hopper; do
    grep -q '"exit_code": 0' "$out/$code/run.json"
    echo "external $code: $(grep wall_time_s "$out/$code/run.json" | tr -d ' ,')"
done
source "$here/external-common.sh"
"$(compare_bin)" discharge --spec "$here/../external/compare/specs/ci_hopper_sand_external_ci.toml" \
    --run "liggghts=$out/liggghts-hopper" --run "mppic=$out/mppic-hopper" \
    --run "two-phase=$out/two-phase-hopper" --out "$out/discharge.md"
echo "external: 6 passed, 0 failed"
