# Shared by the run-*-settling.sh scripts (source it): builds cpfd-compare,
# and writes run.json.
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
compare_bin() {
    if [ -n "${CPFD_COMPARE:-}" ]; then
        echo "$CPFD_COMPARE"
        return
    fi
    (cd "$root" && cargo build --release --quiet -p compare --bin cpfd-compare) >&2
    echo "${CARGO_TARGET_DIR:-$root/target}/release/cpfd-compare"
}
# case_with_end CASE END OUT: CASE with its [time] end set to END seconds,
# written to OUT (the line says which script cut it).
case_with_end() {
    awk -v e="$2" -v by="$(basename "$0")" '/^\[/ { sec = $0 } sec == "[time]" && /^end *=/ { print "end = \"" e " s\"   # " by ": cut from the case'"'"'s end"; next } { print }' \
        "$1" > "$3"
}
# case_first_fill CASE OUT: CASE with only its first [[fill]] table (the
# others, each up to the next table header, dropped) and `_low_fill`
# appended to its name, written to OUT.
case_first_fill() {
    awk -v by="$(basename "$0")" '
        /^\[/ { infill = ($0 == "[[fill]]"); if (infill) nf++ }
        infill && nf > 1 { next }
        /^name *=/ && !named { sub(/" *$/, "_low_fill\""); print $0 "   # " by ": only the first [[fill]] kept"; named = 1; next }
        { print }' "$1" > "$2"
}
# json_num FILE KEY: a number field of a flat JSON file (export.json).
json_num() {
    sed -n "s/^ *\"$2\": *\([-0-9.eE+]*\),*$/\1/p" "$1" | head -1
}
# write_run_json OUT CODE WALL CPU RC CELLS PARCELS STEPS LOG
write_run_json() {
    local out=$1 code=$2 wall=$3 cpu=$4
    shift 4
    cat > "$out" <<JSON
{
  "code": "$code",
  "wall_time_s": $wall,
  "cpu_time_s": $cpu,
  "exit_code": $1,
  "cores": 1,
  "cells": $2,
  "parcels": $3,
  "steps": $4,
  "log": "$5",
  "load_average": "$(cut -d' ' -f1-3 /proc/loadavg)",
  "host_cores": $(nproc),
  "date": "$(date -u +%Y-%m-%dT%H:%M:%SZ)"
}
JSON
}
# timed FILE CMD...: runs CMD (its own redirections inside), writes
# "wall cpu" seconds to FILE (cpu = user + sys of the command and its
# children; on a shared machine wall also counts waiting for a core) and
# returns CMD's exit code.
timed() {
    local file=$1 rc
    shift
    local TIMEFORMAT='%R %U %S'
    set +e
    { time "$@" ; } 2> "$file.raw"
    rc=$?
    set -e
    awk '{ printf "%.3f %.3f\n", $1, $2 + $3 }' "$file.raw" > "$file"
    rm -f "$file.raw"
    return $rc
}

# run_setup PROGRAM DEFAULT_CASE LABEL [CASE.toml] [OUTDIR] [export options...]:
# the common start of the run-*.sh scripts. Sets case_file (default
# cases/DEFAULT_CASE), name, out (default runs/external/LABEL-<case name>,
# made absolute: the scripts cd into it), bin (cpfd-compare) and export_args
# (the options after CASE and OUTDIR); exits 2 when PROGRAM is not installed.
run_setup() {
    local program="$1" default_case="$2" label="$3"
    shift 3
    case_file="${1:-$root/cases/$default_case}"
    name="$(basename "$case_file" .toml)"
    out="${2:-$root/runs/external/$label-$name}"
    out="$(realpath -m "$out")"
    shift $(( $# > 2 ? 2 : $# ))
    export_args=("$@")
    bin="$(compare_bin)"
    command -v "$program" >/dev/null || { echo "$program not installed: run scripts/install-external.sh" >&2; exit 2; }
}

# subset_mesh DIR: the hopper exports' mesh (MPPICFoam, twoPhaseEulerFoam):
# blockMesh, then subsetMesh of the exporter's cellSet `fluid` (the cells
# outside the case's solids; exposed faces -> patch `walls`). blockMesh
# clears constant/polyMesh, so the set comes from system/cellSet.fluid.
subset_mesh() {
    (cd "$1" &&
        blockMesh > log.blockMesh 2>&1 &&
        mkdir -p constant/polyMesh/sets &&
        cp system/cellSet.fluid constant/polyMesh/sets/fluid &&
        subsetMesh fluid -patch walls -overwrite > log.subsetMesh 2>&1) ||
        { echo "mesh of $1 failed, see its log.blockMesh / log.subsetMesh" >&2; exit 1; }
}

# run_gate_stages SOLVER CONTINUE LABEL: runs the two stages of a hopper
# export in $out (stage1/, then `cpfd-compare CONTINUE`, then stage2/), each
# `nice` on one core with its log stage*/log.SOLVER; writes $out/run.json
# (both stages' wall and CPU time together, cells and parcels from
# export.json, steps) and, on success, discharge.csv. Returns the first
# failing step's code.
run_gate_stages() {
    local solver="$1" cont="$2" label="$3" rc=0 wall cpu wall2 cpu2 steps
    cp -r "$out/stage1/0.orig" "$out/stage1/0"
    (cd "$out/stage1" && timed ../time1.txt bash -c "exec nice -n 10 $solver > log.$solver 2>&1") || rc=$?
    if [ "$rc" -eq 0 ]; then
        "$bin" "$cont" "$case_file" "$out"
        (cd "$out/stage2" && timed ../time2.txt bash -c "exec nice -n 10 $solver > log.$solver 2>&1") || rc=$?
    fi
    read -r wall cpu < "$out/time1.txt"
    if [ -f "$out/time2.txt" ]; then
        read -r wall2 cpu2 < "$out/time2.txt"
        wall=$(awk -v a="$wall" -v b="$wall2" 'BEGIN { printf "%.3f", a + b }')
        cpu=$(awk -v a="$cpu" -v b="$cpu2" 'BEGIN { printf "%.3f", a + b }')
    fi
    steps=$(cat "$out"/stage*/log."$solver" | grep -c '^Time = ' || true)
    write_run_json "$out/run.json" "$label" "$wall" "$cpu" "$rc" "$(json_num "$out/export.json" cells)" \
        "$(json_num "$out/export.json" parcels)" "$steps" "stage1/log.$solver stage2/log.$solver"
    echo "$solver hopper: exit $rc, $steps steps, wall $wall s, cpu $cpu s ($out/run.json)"
    if [ "$rc" -ne 0 ]; then
        tail -20 "$out"/stage*/log."$solver" >&2
        return "$rc"
    fi
    "$bin" discharge-series "$out"
}
