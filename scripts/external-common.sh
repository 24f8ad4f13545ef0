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
# json_num FILE KEY: a number field of a flat JSON file (export.json).
json_num() {
    sed -n "s/^ *\"$2\": *\([-0-9.eE+]*\),*$/\1/p" "$1" | head -1
}
# write_run_json OUT CODE WALL RC CELLS PARCELS STEPS LOG
write_run_json() {
    cat > "$1" <<JSON
{
  "code": "$2",
  "wall_time_s": $3,
  "exit_code": $4,
  "cores": 1,
  "cells": $5,
  "parcels": $6,
  "steps": $7,
  "log": "$8",
  "host_cores": $(nproc),
  "date": "$(date -u +%Y-%m-%dT%H:%M:%SZ)"
}
JSON
}
now() { date +%s.%N; }
elapsed() { awk -v a="$1" -v b="$2" 'BEGIN { printf "%.3f", b - a }'; }
