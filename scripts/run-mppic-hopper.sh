#!/usr/bin/env bash
# Runs a hopper case in OpenFOAM v1912 MPPICFoam (one core), as two stages:
#   scripts/run-mppic-hopper.sh [CASE.toml] [OUTDIR] [export options...]
# CASE defaults to cases/ci_hopper_sand.toml, OUTDIR to
# runs/external/mppic-<case name>. Export options go to
# `cpfd-compare export --code mppic` (e.g. --end 0.5, --write-interval 0.01).
# Each stage: blockMesh, subsetMesh of the exporter's cellSet `fluid`
# (the cells outside the case's solids; exposed faces -> patch `walls`),
# then MPPICFoam. Stage 1 runs to the gate time with the gate cells removed;
# `cpfd-compare mppic-continue` carries its parcels into stage 2, whose mesh
# has the gate cells. Writes OUTDIR/stage*/log.*, run.json (wall and CPU
# time of both stages together, exit code, cells, parcels, steps) and
# discharge.csv; exits with the first failing step's code.
set -euo pipefail
source "$(dirname "$0")/external-common.sh"
run_setup MPPICFoam ci_hopper_sand.toml mppic "$@"
case_file="$(realpath "$case_file")"
# shellcheck source=/dev/null
source "$root/scripts/openfoam-env.sh"
rm -rf "$out"
"$bin" export --code mppic "$case_file" "$out" "${export_args[@]}"
subset_mesh "$out/stage1"
subset_mesh "$out/stage2"
run_gate_stages MPPICFoam mppic-continue mppic
