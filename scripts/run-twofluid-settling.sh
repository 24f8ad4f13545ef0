#!/usr/bin/env bash
# Runs a settling case in OpenFOAM v1912 multiphaseEulerFoam (one core):
#   scripts/run-twofluid-settling.sh [CASE.toml] [OUTDIR] [export options...]
# CASE defaults to cases/ci_settling_short.toml, OUTDIR to
# runs/external/two-fluid-<case name>. Export options go to
# `cpfd-compare export --code two-fluid` (e.g. --end 10, --write-interval 1).
# Writes OUTDIR/log.blockMesh, log.multiphaseEulerFoam, run.json (wall time, exit
# code, cells, steps) and profiles.csv; exits with multiphaseEulerFoam's code.
set -euo pipefail
source "$(dirname "$0")/external-common.sh"
run_setup multiphaseEulerFoam ci_settling_short.toml two-fluid "$@"
# shellcheck source=/dev/null
source "$root/scripts/openfoam-env.sh"
rm -rf "$out"
"$bin" export --code two-fluid "$case_file" "$out" "${export_args[@]}"
cd "$out"
blockMesh > log.blockMesh 2>&1 || { echo "blockMesh failed, see $out/log.blockMesh" >&2; exit 1; }
rc=0
timed time.txt bash -c 'exec multiphaseEulerFoam > log.multiphaseEulerFoam 2>&1' || rc=$?
read -r wall cpu < time.txt
steps=$(grep -c '^Time = ' log.multiphaseEulerFoam || true)
write_run_json run.json two-fluid "$wall" "$cpu" "$rc" "$(json_num export.json cells)" "$(json_num export.json parcels)" "$steps" log.multiphaseEulerFoam
echo "multiphaseEulerFoam: exit $rc, $steps steps, wall $wall s, cpu $cpu s ($out/run.json)"
if [ "$rc" -ne 0 ]; then
    tail -20 log.multiphaseEulerFoam >&2
    exit "$rc"
fi
"$bin" profiles --from two-fluid "$out"
