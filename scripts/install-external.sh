#!/usr/bin/env bash
# Installs the external codes the cross-code checks run against (issue 6):
# LIGGGHTS 3.8 (DEM) and OpenFOAM v1912 (MPPICFoam, multiphaseEulerFoam) with
# its tutorials, from Debian's packages. Idempotent: installs only what is
# missing. --no-install-recommends keeps ParaView and its GUI stack out.
# After it: `source scripts/openfoam-env.sh` before running OpenFOAM tools.
set -euo pipefail
pkgs=(liggghts openfoam openfoam-examples openmpi-bin)
need=()
for p in "${pkgs[@]}"; do
    dpkg -s "$p" >/dev/null 2>&1 || need+=("$p")
done
if [ ${#need[@]} -gt 0 ]; then
    SUDO=""
    [ "$(id -u)" -eq 0 ] || SUDO="sudo"
    $SUDO apt-get update -qq
    DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${need[@]}"
fi
# Smoke check: the binaries are on PATH and start.
here="$(cd "$(dirname "$0")" && pwd)"
# shellcheck source=/dev/null
source "$here/openfoam-env.sh"
command -v liggghts >/dev/null || { echo "liggghts not on PATH" >&2; exit 1; }
command -v blockMesh >/dev/null || { echo "blockMesh not on PATH" >&2; exit 1; }
command -v MPPICFoam >/dev/null || { echo "MPPICFoam not on PATH" >&2; exit 1; }
echo "external codes installed: liggghts $(dpkg-query -W -f='${Version}' liggghts), openfoam $(dpkg-query -W -f='${Version}' openfoam)"
