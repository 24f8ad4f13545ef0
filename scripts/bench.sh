#!/usr/bin/env bash
# Throughput benchmarks (issue 8), one command that regenerates the report:
#
#   scripts/bench.sh [--quick] [CASE.toml ...]
#
# 1. builds cpfd and cpfd-compare in release mode;
# 2. kernel benchmarks (benches/kernels.rs, criterion) with 1 and 2 rayon
#    threads: deposit, forces, push, one pressure PCG solve, the packing
#    solve, and STREAM copy/triad (the machine's memory bandwidth);
# 3. each case of the list (default: cases/ci_settling_davis.toml,
#    cases/bench_settling.toml, cases/ci_hopper_sand.toml; a missing case is
#    skipped with a notice) run by `cpfd run` with RAYON_NUM_THREADS 1 and 2
#    under /usr/bin/time -v (peak memory), its summary.json kept;
# 4. the same setups in MPPICFoam (scripts/run-mppic-settling.sh, or
#    scripts/run-mppic-hopper.sh for a case with solids; both use
#    `cpfd-compare export --code mppic`: cpfd's own initial parcels, same
#    cells and end time, Δt = the case's max_dt), installed by
#    scripts/install-external.sh if missing; a case the exporter refuses is
#    skipped with a notice;
# 4b. the hopper with the same grains (cases/ci_hopper_coarse_sand.toml, to
#    0.55 s) in cpfd and in LIGGGHTS (scripts/run-liggghts-hopper.sh, no
#    coarse-graining) and MPPICFoam, one core each: accuracy against
#    Beverloo and CPU time;
# 5. a scaling run: generated columns with ≈1e5, 1e6, 3e6 and 1e7 parcels (64
#    per cell), a few steps each, one thread;
# 6. the speed-up: the same cases with one thread, built from the baseline
#    revision BENCH_BASELINE (default: the merge base with main; "none"
#    skips it), exported with `git archive` and built in its own target dir;
#    each baseline run is followed by a run of the current build, and the
#    speed-up compares that adjacent pair;
# 7. scripts/bench_report.py writes docs/performance.md from all of it.
#
# --quick: short criterion runs, scaling to 1e6 only, 32 MiB STREAM arrays
# (a smoke test of the script, not a measurement).
# Environment: BENCH_OUT (default runs/bench), BENCH_THREADS ("1 2"),
# BENCH_SCALING (parcel counts), BENCH_SCALING_STEPS (3), BENCH_MPPIC (1; 0
# skips MPPICFoam), BENCH_LIGGGHTS (1; 0 skips LIGGGHTS), BENCH_REPORT
# (docs/performance.md), CARGO_TARGET_DIR.
# On a shared machine run it as `nice -n 10 scripts/bench.sh`: the report
# records the load average before and after.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
cd "$root"
# case_with_end (the same root).
source scripts/external-common.sh
export HDF5_USE_FILE_LOCKING=FALSE
quick=0
cases=()
for a in "$@"; do
    case "$a" in
        --quick) quick=1 ;;
        -h|--help) sed -n '2,30p' "$0"; exit 0 ;;
        *) cases+=("$a") ;;
    esac
done
if [ ${#cases[@]} -eq 0 ]; then
    cases=(cases/ci_settling_davis.toml cases/bench_settling.toml cases/ci_hopper_sand.toml)
fi
out="$(realpath -m "${BENCH_OUT:-$root/runs/bench}")"
threads="${BENCH_THREADS:-1 2}"
steps="${BENCH_SCALING_STEPS:-3}"
if [ "$quick" -eq 1 ]; then
    scaling="${BENCH_SCALING:-1e5 1e6}"
    crit=(--warm-up-time 0.5 --measurement-time 1 --sample-size 10)
    export CPFD_STREAM_MIB=32
else
    scaling="${BENCH_SCALING:-1e5 1e6 3e6 1e7}"
    crit=()
    unset CPFD_STREAM_MIB
fi
report="${BENCH_REPORT:-$root/docs/performance.md}"
target="${CARGO_TARGET_DIR:-$root/target}"
rm -rf "$out"
mkdir -p "$out"
notices="$out/notices.txt"
: > "$notices"
notice() { echo "bench: $*" >&2; echo "$*" >> "$notices"; }

# --- the machine -------------------------------------------------------------
{
    echo "cpu=$(sed -n 's/^model name[[:space:]]*: //p' /proc/cpuinfo | head -1)"
    echo "cores=$(nproc)"
    echo "mem_kib=$(sed -n 's/^MemTotal: *\([0-9]*\) kB/\1/p' /proc/meminfo)"
    echo "caches=$(lscpu 2>/dev/null | sed -n 's/^\(L[123][di]* cache\): *\(.*\)/\1 \2/p' | paste -sd ';' -)"
    echo "date=$(date -u +%Y-%m-%dT%H:%M:%SZ)"
    echo "commit=$(git rev-parse HEAD)$(git diff --quiet HEAD 2>/dev/null || echo '+uncommitted')"
    echo "branch=$(git rev-parse --abbrev-ref HEAD)"
    echo "rustc=$(rustc --version)"
    echo "kernel=$(uname -sr)"
    echo "uptime_start=$(uptime)"
    echo "quick=$quick"
} > "$out/machine.txt"

# --- build -------------------------------------------------------------------
cargo build --release --quiet -p cpfd -p compare --bins
cpfd="$target/release/cpfd"
export CPFD_COMPARE="$target/release/cpfd-compare"

# --- kernel benchmarks -------------------------------------------------------
export CRITERION_HOME="$out/criterion"
for t in $threads; do
    filter=()
    [ "$t" = 1 ] || filter=("${t}t")
    RAYON_NUM_THREADS=$t cargo bench --quiet --bench kernels -- "${filter[@]}" "${crit[@]}" \
        > "$out/kernels-${t}t.txt" 2>&1 || { notice "kernel benchmarks with $t threads failed (see kernels-${t}t.txt)"; }
done

# --- whole cases -------------------------------------------------------------
run_cpfd() { # CASE OUTDIR THREADS
    local c=$1 d=$2 t=$3
    mkdir -p "$d"
    local rc=0
    RAYON_NUM_THREADS=$t /usr/bin/time -v -o "$d/time.txt" \
        "$cpfd" run "$c" --out "$d/run" --quiet > "$d/log.txt" 2>&1 || rc=$?
    echo "$rc" > "$d/exit_code"
    [ "$rc" -eq 0 ] || notice "cpfd run $c with $t threads failed (exit $rc, see $d/log.txt)"
}
mppic_ready=0
if [ "${BENCH_MPPIC:-1}" = 1 ]; then
    if command -v MPPICFoam >/dev/null 2>&1 || scripts/install-external.sh > "$out/install-external.txt" 2>&1; then
        mppic_ready=1
    else
        notice "MPPICFoam could not be installed (see install-external.txt): no cross-code timing"
    fi
fi
: > "$out/cases.txt"
for c in "${cases[@]}"; do
    if [ ! -f "$c" ]; then
        notice "case $c not found: skipped"
        continue
    fi
    name="$(basename "$c" .toml)"
    echo "$name $(realpath "$c")" >> "$out/cases.txt"
    "$cpfd" check "$c" > "$out/check-$name.txt" 2>&1 || notice "cpfd check $c failed"
    for t in $threads; do
        run_cpfd "$c" "$out/cases/$name/${t}t" "$t"
    done
    if [ "$mppic_ready" = 1 ]; then
        mdir="$out/mppic/$name"
        rc=0
        # A case with solids gets the exporter's hopper setup (a staircase
        # mesh, two stages around the gate), run by its own script; both
        # run to the case's end time.
        if grep -q '^\[\[solid\]\]' "$c"; then
            scripts/run-mppic-hopper.sh "$c" "$mdir" > "$out/mppic-$name.txt" 2>&1 || rc=$?
        else
            scripts/run-mppic-settling.sh "$c" "$mdir" > "$out/mppic-$name.txt" 2>&1 || rc=$?
        fi
        [ "$rc" -eq 0 ] || notice "MPPICFoam on $name: not run or failed (exit $rc, see mppic-$name.txt)"
    fi
done

# --- the hopper against LIGGGHTS -----------------------------------------------
# cases/ci_hopper_coarse_sand.toml (the hopper with the very grains a DEM run
# can hold, ≈ 54 000 of them, as scripts/crosscheck.sh runs it) to 0.55 s in
# cpfd, in LIGGGHTS (no coarse-graining, E 1 MPa) and in MPPICFoam
# (scripts/run-mppic-hopper.sh, cpfd's initial parcels), one core each; the
# rates by `cpfd-compare discharge` with the cross-check's spec (its pair
# checks may fail: the report gives each code's accuracy and cost).
# BENCH_LIGGGHTS=0 skips it (LIGGGHTS takes ≈ 15–20 CPU-min).
gcase=cases/ci_hopper_coarse_sand.toml
gspec=external/compare/specs/ci_hopper_coarse_sand_crosscheck.toml
if [ "${BENCH_LIGGGHTS:-1}" = 1 ] && [ -f "$gcase" ]; then
    g="$out/liggghts"
    mkdir -p "$g"
    date -u +%Y-%m-%dT%H:%M:%SZ > "$g/started"
    case_with_end "$gcase" 0.55 "$g/ci_hopper_coarse_sand.toml"
    run_cpfd "$g/ci_hopper_coarse_sand.toml" "$g/cpfd" 1
    rc=0
    scripts/run-liggghts-hopper.sh "$gcase" "$g/liggghts" --coarse-grain 1 --youngs 1e6 --end 0.55 \
        > "$g/liggghts.txt" 2>&1 || rc=$?
    [ "$rc" -eq 0 ] || notice "LIGGGHTS on ci_hopper_coarse_sand: not run or failed (exit $rc, see liggghts/liggghts.txt)"
    rc=0
    if [ "$mppic_ready" = 1 ]; then
        scripts/run-mppic-hopper.sh "$gcase" "$g/mppic" --end 0.55 > "$g/mppic.txt" 2>&1 || rc=$?
        [ "$rc" -eq 0 ] || notice "MPPICFoam on ci_hopper_coarse_sand: not run or failed (exit $rc, see liggghts/mppic.txt)"
    fi
    runs=(--run cpfd="$g/cpfd/run")
    for l in liggghts mppic; do
        [ -f "$g/$l/discharge.csv" ] && runs+=(--run "$l=$g/$l")
    done
    "$CPFD_COMPARE" discharge --spec "$gspec" "${runs[@]}" \
        --out "$g/discharge.md" > /dev/null 2> "$g/discharge.err" || true
fi

# --- baseline ----------------------------------------------------------------
base="${BENCH_BASELINE:-$(git merge-base HEAD main 2>/dev/null || echo none)}"
if [ "$base" != none ] && [ "$(git rev-parse "$base")" != "$(git rev-parse HEAD)" ]; then
    base="$(git rev-parse "$base")"
    echo "baseline=$base" >> "$out/machine.txt"
    src="$out/baseline-src"
    mkdir -p "$src"
    git archive "$base" | tar -x -C "$src"
    if (cd "$src" && CARGO_TARGET_DIR="$target/bench-baseline" cargo build --release --quiet -p cpfd --bin cpfd) \
        > "$out/baseline-build.txt" 2>&1; then
        while read -r name path; do
            mkdir -p "$out/baseline/$name"
            rc=0
            RAYON_NUM_THREADS=1 /usr/bin/time -v -o "$out/baseline/$name/time.txt" \
                "$target/bench-baseline/release/cpfd" run "$path" --out "$out/baseline/$name/run" --quiet \
                > "$out/baseline/$name/log.txt" 2>&1 || rc=$?
            [ "$rc" -eq 0 ] || notice "baseline run of $name failed (exit $rc)"
            # The current build again, right after: the speed-up compares
            # this adjacent pair (the machine's load drifts over the run).
            run_cpfd "$path" "$out/paired/$name" 1
        done < "$out/cases.txt"
    else
        notice "baseline $base did not build (see baseline-build.txt): no speed-up"
    fi
    rm -rf "$src"
fi

# --- scaling -----------------------------------------------------------------
# A column of 2.5 mm cells, k × k × 50, filled to 40 layers at θp 0.1 with 64
# parcels per cell on a lattice: k = round(sqrt(N / (64 · 40))).
scale_case() { # N FILE
    local k
    k=$(awk -v n="$1" 'BEGIN { k = int(sqrt(n / 2560) + 0.5); if (k < 1) k = 1; print k }')
    local l
    l=$(awk -v k="$k" 'BEGIN { printf "%.6g", k * 0.0025 }')
    cat > "$2" <<TOML
# Generated by scripts/bench.sh (scaling run): ≈$1 parcels.
version = 1
name = "scale_$1"
seed = 1
gravity = [0.0, 0.0, -9.81]

[domain]
origin = [0.0, 0.0, 0.0]
size = [$l, $l, 0.125]
cells = [$k, $k, 50]

[boundaries]
z_high = { type = "pressure_outlet", pressure = 0.0 }

[fluid]
density = 998.0
viscosity = 1.0e-3

[[species]]
name = "glass"
density = 2500.0
size = { distribution = "fixed", diameter = 200e-6 }

[[fill]]
species = "glass"
region = { shape = "box", min = [0.0, 0.0, 0.0], max = [$l, $l, 0.1] }
volume_fraction = 0.10
parcels_per_cell = 64
placement = "lattice"

[drag]
hindrance = "gidaspow_ettehadieh"

[stress]
ps = 10.0
beta = 3.0
theta_cp = 0.6
epsilon = 1e-7

[walls]
normal_restitution = 0.3
tangential_restitution = 0.9

[time]
end = $(awk -v s="$steps" 'BEGIN { printf "%.6g", s * 1e-3 }')
max_dt = 1e-3

[output]
vtu = false
hdf5 = false
TOML
}
mkdir -p "$out/scaling"
for n in $scaling; do
    f="$out/scaling/scale_$n.toml"
    scale_case "$n" "$f"
    "$cpfd" check "$f" > "$out/scaling/check-$n.txt" 2>&1 || notice "cpfd check $f failed"
    run_cpfd "$f" "$out/scaling/$n" 1
done

echo "uptime_end=$(uptime)" >> "$out/machine.txt"
python3 scripts/bench_report.py "$out" "$report"
# The MPPICFoam ratios and the other targets, as in the report.
sed -n "/^## The issue's targets/,/^## What limits/p" "$report" | grep '^| [^-t]' || true
echo "report: $report (raw results in $out)"
