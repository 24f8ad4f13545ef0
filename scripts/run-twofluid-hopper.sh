#!/usr/bin/env bash
# Runs a hopper case in OpenFOAM v1912 twoPhaseEulerFoam (one core, no
# MPI), as the same two stages as run-mppic-hopper.sh:
#   scripts/run-twofluid-hopper.sh [CASE.toml] [OUTDIR] [export options...]
# CASE defaults to cases/ci_hopper_sand.toml, OUTDIR to
# runs/external/twofluid-<case name>. Export options go to
# `cpfd-compare export --code two-fluid` (e.g. --end 0.45,
# --write-interval 0.01, --max-co 0.2, --alpha-max 0.63).
# Each stage: blockMesh + subsetMesh (subset_mesh in external-common.sh),
# then twoPhaseEulerFoam. Stage 1 runs to the gate time with the gate cells
# removed; `cpfd-compare two-fluid-continue` maps its last fields onto
# stage 2's mesh (gate cells open). Writes OUTDIR/stage*/log.*, run.json
# (wall and CPU time of both stages together, exit code, cells, steps) and
# discharge.csv; exits with the first failing step's code.
set -euo pipefail
source "$(dirname "$0")/external-common.sh"
run_setup twoPhaseEulerFoam ci_hopper_sand.toml twofluid "$@"
case_file="$(realpath "$case_file")"
# shellcheck source=/dev/null
source "$root/scripts/openfoam-env.sh"
rm -rf "$out"
"$bin" export --code two-fluid "$case_file" "$out" "${export_args[@]}"
subset_mesh "$out/stage1"
subset_mesh "$out/stage2"
run_gate_stages twoPhaseEulerFoam two-fluid-continue two-phase
