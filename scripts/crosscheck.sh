#!/usr/bin/env bash
# The cross-code comparison of issue 6 in one command: cpfd, MPPICFoam,
# multiphaseEulerFoam (and optionally LIGGGHTS) on the bimodal settling case,
# cpfd, LIGGGHTS, MPPICFoam and twoPhaseEulerFoam on the hopper; then `cpfd-compare fronts` and
# `cpfd-compare discharge`, both tables printed, and the report with its
# plots written from this run: docs/crosscheck.md for `--size full` (the
# full-size comparison of issue 6), docs/crosscheck-ci.md for the CI size:
#
#   scripts/crosscheck.sh [OUTDIR] [--size ci|full] [--liggghts-settling] [--docs DIR]
#
# OUTDIR defaults to runs/crosscheck-<size>. --docs defaults to docs/ (the
# markdown and its png files go there, named after it). Needs the external codes
# (scripts/install-external.sh) and a Python with matplotlib ($PYTHON,
# default .venv/bin/python).
#
# Sizes:
#  * ci (default): settling cases/ci_settling_davis.toml (100 s; MPPICFoam at
#    Δt 10 ms, multiphaseEulerFoam at its adaptive Δt ≤ 50 ms, outputs every
#    2 s, as docs/validation/sedimentation.md); hopper
#    cases/ci_hopper_sand.toml to 0.45 s for every code, LIGGGHTS with the
#    options of run-external-ci.sh (coarse-grain 3, E 1 MPa, cpfd's fill
#    below 3 cm), compared by external/compare/specs/ci_hopper_sand_crosscheck.toml
#    (0.35–0.45 s; its header says why not the 0.4–0.9 s window); cpfd
#    also runs the case with that same fill (its first [[fill]] band only,
#    1–3 cm: `cpfd-low-fill`), so that one cpfd run has LIGGGHTS' fill.
#  * full: settling cases/settling_davis.toml (500 s, outputs every 5 s);
#    hopper to 0.9 s with LIGGGHTS' whole fill, compared by
#    external/compare/specs/ci_hopper_sand.toml. Run once (2026-12-25 at
#    fe6eeef, one core per code beside other work: 2 h 24 min in all,
#    MPPICFoam's 500 s settling 46 min and LIGGGHTS' two hoppers 72 min of it).
#
# Both sizes add the hopper with the same grains in every code:
# cases/ci_hopper_coarse_sand.toml (the same bin with a 0.6–1.8 mm sand, so
# that LIGGGHTS holds the very grains cpfd's and MPPICFoam's parcels stand
# for, ≈ 54 000 of them, with no coarse-graining) to 0.55 s, every code with
# the whole fill, compared by
# external/compare/specs/ci_hopper_coarse_sand_crosscheck.toml (0.35–0.55 s).
# LIGGGHTS takes ≈ 16 CPU-min of it.
#
# LIGGGHTS is not run on the settling case unless --liggghts-settling is
# given: the viscous Davis liquid limits its time step to ≈ 3 µs, which is
# 3·10⁷ DEM steps for the CI case's 100 s (about 80 CPU-min at the per-step
# cost of the CI settling run); its fronts are then in the table and plot.
#
# Every code runs on one core (cpfd with RAYON_NUM_THREADS=1), under nice,
# one after the other. A failed run is reported and the rest goes on. The
# exit code is that of the first `cpfd-compare discharge` that fails (a
# spec check outside its tolerance), else that of `cpfd-compare fronts`,
# else 1 if a run failed; the doc is written in every case.
set -uo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
root="$(cd "$here/.." && pwd)"
size=ci
out=""
docs="$root/docs"
liggghts_settling=0
cmdline="scripts/crosscheck.sh $*"
started="$(date -u +%Y-%m-%dT%H:%M:%SZ)"
t0=$SECONDS
while [ $# -gt 0 ]; do
    case "$1" in
        --size) size="$2"; shift 2 ;;
        --size=*) size="${1#--size=}"; shift ;;
        --docs) docs="$2"; shift 2 ;;
        --liggghts-settling) liggghts_settling=1; shift ;;
        -h|--help) sed -n '2,36p' "$0"; exit 0 ;;
        -*) echo "unknown option $1" >&2; exit 2 ;;
        *) [ -z "$out" ] || { echo "one OUTDIR only" >&2; exit 2; }; out="$1"; shift ;;
    esac
done
out="$(realpath -m "${out:-$root/runs/crosscheck-$size}")"
docs="$(realpath -m "$docs")"
py="${PYTHON:-$root/.venv/bin/python}"
"$py" -c "import matplotlib, numpy" 2>/dev/null ||
    { echo "$py has no matplotlib/numpy: set PYTHON" >&2; exit 2; }

case "$size" in
    ci)
        settle_case="cases/ci_settling_davis.toml"
        settle_opts=(--end 100 --write-interval 2)
        hopper_end=0.45
        hopper_spec="external/compare/specs/ci_hopper_sand_crosscheck.toml"
        liggghts_hopper_opts=(--youngs 1e6 --fill-top 0.03 --end "$hopper_end")
        liggghts_settle_opts=(--particles 1000 --youngs 1e6)
        # cpfd with LIGGGHTS' fill: ci_hopper_sand's first fill band is
        # z = 1–3 cm, exactly cpfd's parcels below --fill-top 0.03.
        low_fill=1
        ;;
    full)
        settle_case="cases/settling_davis.toml"
        settle_opts=(--end 500 --write-interval 5)
        hopper_end=0.9
        hopper_spec="external/compare/specs/ci_hopper_sand.toml"
        liggghts_hopper_opts=(--youngs 1e6 --end "$hopper_end")
        liggghts_settle_opts=(--youngs 1e6)
        low_fill=0
        ;;
    *) echo "--size must be ci or full" >&2; exit 2 ;;
esac
hopper_case="cases/ci_hopper_sand.toml"
grains_case="cases/ci_hopper_coarse_sand.toml"
grains_end=0.55
grains_spec="external/compare/specs/ci_hopper_coarse_sand_crosscheck.toml"

mkdir -p "$out" "$docs"
source "$here/external-common.sh"
target="${CARGO_TARGET_DIR:-$root/target}"
echo "== build (release): cpfd, cpfd-compare"
(cd "$root" && nice -n 10 cargo build --release --quiet -p cpfd -p compare --bins) ||
    { echo "build failed" >&2; exit 1; }
cpfd="$target/release/cpfd"
export CPFD_COMPARE="$target/release/cpfd-compare"
B="$CPFD_COMPARE"

failed=()
# note NAME RC: records a failed run.
note() {
    if [ "$2" -ne 0 ]; then
        failed+=("$1 (exit $2)")
        echo "!! $1 failed with exit code $2" >&2
    fi
}

# run_cpfd CASE DIR [END]: cpfd on one core, timed; with END, a copy of the
# case with [time] end = END s (written to OUTDIR/cases/) is run instead.
# Writes DIR/run.json like the external scripts (cores: summary.json's threads).
run_cpfd() {
    local case_file="$1" dir="$2" end="${3:-}" rc=0
    [ "${case_file#/}" != "$case_file" ] || case_file="$root/$case_file"
    if [ -n "$end" ]; then
        mkdir -p "$out/cases"
        local copy
        copy="$out/cases/$(basename "$case_file")"
        case_with_end "$case_file" "$end" "$copy"
        case_file="$copy"
    fi
    timed "$dir.time" bash -c 'export RAYON_NUM_THREADS=1; exec nice -n 10 "$0" run "$1" --out "$2" --force --quiet > "$2.log" 2>&1' \
        "$cpfd" "$case_file" "$dir" || rc=$?
    local wall cpu threads steps parcels
    read -r wall cpu < "$dir.time"
    mkdir -p "$dir"
    steps=$(json_num "$dir/summary.json" steps)
    parcels=$(json_num "$dir/summary.json" parcels_present)
    threads=$(json_num "$dir/summary.json" threads)
    write_run_json "$dir/run.json" cpfd "$wall" "$cpu" "$rc" 0 "${parcels:-0}" "${steps:-0}" "$(basename "$dir").log"
    sed -i "s/\"cores\": 1,/\"cores\": ${threads:-1},/" "$dir/run.json"
    mv "$dir.log" "$dir/cpfd.log" 2>/dev/null && sed -i 's/"log": ".*"/"log": "cpfd.log"/' "$dir/run.json"
    echo "cpfd $(basename "$case_file"): exit $rc, ${steps:-?} steps, wall $wall s, cpu $cpu s ($dir/run.json)"
    return "$rc"
}

s="$out/settling"
h="$out/hopper"
hg="$out/hopper-grains"
mkdir -p "$s" "$h" "$hg"
echo "== settling: $settle_case"
rc=0; run_cpfd "$settle_case" "$s/cpfd" || rc=$?; note "cpfd settling" "$rc"
rc=0; nice -n 10 "$here/run-mppic-settling.sh" "$root/$settle_case" "$s/mppic" --dt 0.01 "${settle_opts[@]}" || rc=$?
note "MPPICFoam settling" "$rc"
rc=0; nice -n 10 "$here/run-twofluid-settling.sh" "$root/$settle_case" "$s/two-fluid" "${settle_opts[@]}" || rc=$?
note "multiphaseEulerFoam settling" "$rc"
settle_runs=("$s/cpfd" "$s/mppic" "$s/two-fluid")
if [ "$liggghts_settling" -eq 1 ]; then
    rc=0; nice -n 10 "$here/run-liggghts-settling.sh" "$root/$settle_case" "$s/liggghts" "${liggghts_settle_opts[@]}" "${settle_opts[@]}" || rc=$?
    note "LIGGGHTS settling" "$rc"
    settle_runs+=("$s/liggghts")
fi

echo "== hopper: $hopper_case to $hopper_end s"
rc=0; run_cpfd "$hopper_case" "$h/cpfd" "$hopper_end" || rc=$?; note "cpfd hopper" "$rc"
[ "$rc" -ne 0 ] || "$B" discharge-series "$h/cpfd" --case "$root/$hopper_case"
if [ "$low_fill" = 1 ]; then
    mkdir -p "$out/cases"
    low_case="$out/cases/$(basename "$hopper_case" .toml)_low_fill.toml"
    case_first_fill "$root/$hopper_case" "$low_case.tmp"
    case_with_end "$low_case.tmp" "$hopper_end" "$low_case"
    rm -f "$low_case.tmp"
    rc=0; run_cpfd "$low_case" "$h/cpfd-low-fill" || rc=$?; note "cpfd hopper (LIGGGHTS' fill)" "$rc"
    [ "$rc" -ne 0 ] || "$B" discharge-series "$h/cpfd-low-fill" --case "$low_case"
fi
rc=0; "$here/run-liggghts-hopper.sh" "$root/$hopper_case" "$h/liggghts" "${liggghts_hopper_opts[@]}" || rc=$?
note "LIGGGHTS hopper" "$rc"
rc=0; "$here/run-mppic-hopper.sh" "$root/$hopper_case" "$h/mppic" --end "$hopper_end" || rc=$?
note "MPPICFoam hopper" "$rc"
rc=0; "$here/run-twofluid-hopper.sh" "$root/$hopper_case" "$h/two-phase" --end "$hopper_end" || rc=$?
note "twoPhaseEulerFoam hopper" "$rc"

echo "== hopper, the same grains in every code: $grains_case to $grains_end s"
rc=0; run_cpfd "$grains_case" "$hg/cpfd" "$grains_end" || rc=$?; note "cpfd hopper (same grains)" "$rc"
[ "$rc" -ne 0 ] || "$B" discharge-series "$hg/cpfd" --case "$root/$grains_case"
rc=0; "$here/run-liggghts-hopper.sh" "$root/$grains_case" "$hg/liggghts" --coarse-grain 1 --youngs 1e6 --end "$grains_end" || rc=$?
note "LIGGGHTS hopper (same grains)" "$rc"
rc=0; "$here/run-mppic-hopper.sh" "$root/$grains_case" "$hg/mppic" --end "$grains_end" || rc=$?
note "MPPICFoam hopper (same grains)" "$rc"
rc=0; "$here/run-twofluid-hopper.sh" "$root/$grains_case" "$hg/two-phase" --end "$grains_end" || rc=$?
note "twoPhaseEulerFoam hopper (same grains)" "$rc"

echo "== settling comparison (cpfd-compare fronts)"
present=()
for d in "${settle_runs[@]}"; do
    if [ -f "$d/monitors.csv" ] || [ -f "$d/profiles.csv" ]; then present+=("$d"); fi
done
fronts_rc=0
"$B" fronts "$root/$settle_case" "${present[@]}" --out "$out/fronts.csv" --series "$out/fronts-series.csv" \
    | tee "$out/fronts.md" || fronts_rc=$?
echo "cpfd-compare fronts: exit $fronts_rc"

# compare_hopper DIR SPEC NAME: `cpfd-compare discharge` of the runs in DIR
# into OUTDIR/NAME.md (and .json, .err); prints and returns its exit code.
compare_hopper() {
    local dir="$1" spec="$2" name="$3" runs=() rc=0
    for l in cpfd cpfd-low-fill liggghts mppic two-phase; do
        if [ -f "$dir/$l/monitors.csv" ] || [ -f "$dir/$l/discharge.csv" ]; then runs+=(--run "$l=$dir/$l"); fi
    done
    echo "== hopper comparison (cpfd-compare discharge, $spec)"
    "$B" discharge --spec "$root/$spec" "${runs[@]}" --out "$out/$name.md" 2> "$out/$name.err" || rc=$?
    cat "$out/$name.err" >&2
    echo "cpfd-compare discharge ($name): exit $rc"
    return "$rc"
}
discharge_rc=0
compare_hopper "$h" "$hopper_spec" discharge || discharge_rc=$?
grains_rc=0
compare_hopper "$hg" "$grains_spec" discharge-grains || grains_rc=$?

cat > "$out/crosscheck.json" <<JSON
{
  "command": "$cmdline",
  "size": "$size",
  "started": "$started",
  "date": "$(date -u +%Y-%m-%dT%H:%M:%SZ)",
  "total_wall_s": $((SECONDS - t0)),
  "commit": "$(git -C "$root" rev-parse --short HEAD)$(git -C "$root" diff --quiet HEAD -- src external scripts cases || echo "+changes")",
  "nproc": $(nproc),
  "cpu_model": "$(lscpu | sed -n 's/^Model name: *//p' | head -1)",
  "load_average": "$(cut -d' ' -f1-3 /proc/loadavg)",
  "settling_case": "$settle_case",
  "hopper_case": "$hopper_case",
  "hopper_end_s": $hopper_end,
  "hopper_spec": "$hopper_spec",
  "liggghts_settling": $liggghts_settling,
  "fronts_exit_code": $fronts_rc,
  "discharge_exit_code": $discharge_rc,
  "grains_case": "$grains_case",
  "grains_end_s": $grains_end,
  "grains_spec": "$grains_spec",
  "grains_exit_code": $grains_rc,
  "failed_runs": [$(for f in "${failed[@]+"${failed[@]}"}"; do printf '"%s",' "$f"; done | sed 's/,$//')]
}
JSON

echo "== plots and the report in $docs (crosscheck_report.py names it after the size)"
"$py" "$here/plot_crosscheck.py" "$out" "$docs" || note "plot_crosscheck.py" $?
"$py" "$here/crosscheck_report.py" "$out" "$docs" || note "crosscheck_report.py" $?

if [ "${#failed[@]}" -gt 0 ]; then
    echo "failed: ${failed[*]}" >&2
fi
if [ "$discharge_rc" -ne 0 ]; then
    echo "crosscheck: the hopper comparison failed (exit $discharge_rc): see $out/discharge.md" >&2
    exit "$discharge_rc"
fi
if [ "$grains_rc" -ne 0 ]; then
    echo "crosscheck: the same-grains hopper comparison failed (exit $grains_rc): see $out/discharge-grains.md" >&2
    exit "$grains_rc"
fi
if [ "$fronts_rc" -ne 0 ]; then exit "$fronts_rc"; fi
[ "${#failed[@]}" -eq 0 ] || exit 1
echo "crosscheck: all checks passed"
