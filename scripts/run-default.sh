#!/usr/bin/env bash
# Sets up the machine and runs the default case; results go to runs/settling_mono/
# (replacing an earlier run there: --force).
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
cargo run --release -- run cases/settling_mono.toml --force "$@"
