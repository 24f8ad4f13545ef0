#!/usr/bin/env bash
# Runs a hopper case in LIGGGHTS 3.8 (DEM, coarse-grained sand, air ignored, one core):
#   scripts/run-liggghts-hopper.sh [CASE.toml] [OUTDIR] [export options...]
# CASE defaults to cases/ci_hopper_sand.toml, OUTDIR to
# runs/external/liggghts-<case name>. Export options go to
# `cpfd-compare export --code liggghts` (e.g. --coarse-grain 3, --youngs 1e6,
# --fill-top 0.03, --end 0.5). Writes OUTDIR/log.liggghts (and screen.txt),
# discharge.txt (mass above the discharge plane against time), run.json
# (wall time, CPU time, exit code, particles, steps) and discharge.csv
# (the discharged mass, `cpfd-compare discharge-series`); exits with
# LIGGGHTS' code.
set -euo pipefail
source "$(dirname "$0")/external-common.sh"
run_setup liggghts ci_hopper_sand.toml liggghts "$@"
rm -rf "$out"
"$bin" export --code liggghts "$case_file" "$out" "${export_args[@]}"
cd "$out"
rc=0
# Not `-screen none`: LIGGGHTS 3.8's STL reader prints to the screen and
# crashes when there is none.
timed time.txt bash -c 'exec nice -n 10 liggghts -in in.liggghts -log log.liggghts -nocite > screen.txt 2>&1' || rc=$?
read -r wall cpu < time.txt
steps=$(json_num export.json steps)
write_run_json run.json liggghts "$wall" "$cpu" "$rc" 0 "$(json_num export.json parcels)" "$steps" log.liggghts
echo "LIGGGHTS hopper: exit $rc, $steps steps, wall $wall s, cpu $cpu s ($out/run.json)"
if [ "$rc" -ne 0 ]; then
    tail -20 log.liggghts >&2
    exit "$rc"
fi
"$bin" discharge-series "$out"
