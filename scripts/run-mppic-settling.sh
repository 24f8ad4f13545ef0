#!/usr/bin/env bash
# Runs a settling case in OpenFOAM v1912 MPPICFoam (one core):
#   scripts/run-mppic-settling.sh [CASE.toml] [OUTDIR] [export options...]
# CASE defaults to cases/ci_settling_short.toml, OUTDIR to
# runs/external/mppic-<case name>. Export options go to
# `cpfd-compare export --code mppic` (e.g. --packing explicit --explicit-e 0.5, --end 0.1).
# Writes OUTDIR/log.blockMesh, log.MPPICFoam, run.json (wall time, exit
# code, cells, parcels, steps) and profiles.csv; exits with MPPICFoam's code.
set -euo pipefail
source "$(dirname "$0")/external-common.sh"
run_setup MPPICFoam ci_settling_short.toml mppic "$@"
# shellcheck source=/dev/null
source "$root/scripts/openfoam-env.sh"
rm -rf "$out"
"$bin" export --code mppic "$case_file" "$out" "${export_args[@]}"
cd "$out"
blockMesh > log.blockMesh 2>&1 || { echo "blockMesh failed, see $out/log.blockMesh" >&2; exit 1; }
rc=0
timed time.txt bash -c 'exec MPPICFoam > log.MPPICFoam 2>&1' || rc=$?
read -r wall cpu < time.txt
steps=$(grep -c '^Time = ' log.MPPICFoam || true)
write_run_json run.json mppic "$wall" "$cpu" "$rc" "$(json_num export.json cells)" "$(json_num export.json parcels)" "$steps" log.MPPICFoam
echo "MPPICFoam: exit $rc, $steps steps, wall $wall s, cpu $cpu s ($out/run.json)"
if [ "$rc" -ne 0 ]; then
    tail -20 log.MPPICFoam >&2
    exit "$rc"
fi
"$bin" profiles --from openfoam "$out"
