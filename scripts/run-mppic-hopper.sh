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
cp -r "$out/stage1/0.orig" "$out/stage1/0"
rc=0
cd "$out/stage1"
timed ../time1.txt bash -c 'exec nice -n 10 MPPICFoam > log.MPPICFoam 2>&1' || rc=$?
if [ "$rc" -eq 0 ]; then
    "$bin" mppic-continue "$case_file" "$out"
    cd "$out/stage2"
    timed ../time2.txt bash -c 'exec nice -n 10 MPPICFoam > log.MPPICFoam 2>&1' || rc=$?
fi
cd "$out"
read -r wall cpu < time1.txt
if [ -f time2.txt ]; then
    read -r wall2 cpu2 < time2.txt
    wall=$(awk -v a="$wall" -v b="$wall2" 'BEGIN { printf "%.3f", a + b }')
    cpu=$(awk -v a="$cpu" -v b="$cpu2" 'BEGIN { printf "%.3f", a + b }')
fi
steps=$(cat stage*/log.MPPICFoam | grep -c '^Time = ' || true)
write_run_json run.json mppic "$wall" "$cpu" "$rc" "$(json_num export.json cells)" "$(json_num export.json parcels)" "$steps" "stage1/log.MPPICFoam stage2/log.MPPICFoam"
echo "MPPICFoam hopper: exit $rc, $steps steps, wall $wall s, cpu $cpu s ($out/run.json)"
if [ "$rc" -ne 0 ]; then
    tail -20 stage*/log.MPPICFoam >&2
    exit "$rc"
fi
"$bin" discharge-series "$out"
