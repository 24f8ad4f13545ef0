#!/usr/bin/env bash
# Runs a settling case in LIGGGHTS 3.8 (DEM, liquid as external forces, one core):
#   scripts/run-liggghts-settling.sh [CASE.toml] [OUTDIR] [export options...]
# CASE defaults to cases/ci_settling_short.toml, OUTDIR to
# runs/external/liggghts-<case name>. Export options go to
# `cpfd-compare export --code liggghts` (e.g. --particles 3000, --youngs 1e7).
# Writes OUTDIR/log.liggghts, run.json (wall time, exit code, particles,
# steps) and profiles.csv; exits with LIGGGHTS' code.
set -euo pipefail
source "$(dirname "$0")/external-common.sh"
run_setup liggghts ci_settling_short.toml liggghts "$@"
rm -rf "$out"
"$bin" export --code liggghts "$case_file" "$out" "${export_args[@]}"
cd "$out"
rc=0
timed time.txt liggghts -in in.liggghts -log log.liggghts -screen none -nocite || rc=$?
read -r wall cpu < time.txt
steps=$(json_num export.json steps)
write_run_json run.json liggghts "$wall" "$cpu" "$rc" 0 "$(json_num export.json parcels)" "$steps" log.liggghts
echo "LIGGGHTS: exit $rc, $steps steps, wall $wall s, cpu $cpu s ($out/run.json)"
if [ "$rc" -ne 0 ]; then
    tail -20 log.liggghts >&2
    exit "$rc"
fi
"$bin" profiles --from liggghts "$out"
