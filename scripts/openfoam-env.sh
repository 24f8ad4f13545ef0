# Source this (bash) before running OpenFOAM tools from Debian's `openfoam`
# package (v1912). The binaries are already on PATH (/usr/bin); what they
# need is the data folder: without WM_PROJECT_DIR every solver stops with
# "Could not find mandatory etc entry 'controlDict'". `dpkg -L openfoam`
# shows it is /usr/share/openfoam (etc/ with controlDict, caseDicts, …).
# Sourcing the package's etc/bashrc is not needed and expects a source build.
export WM_PROJECT=OpenFOAM
export WM_PROJECT_VERSION=v1912
export WM_PROJECT_DIR=/usr/share/openfoam
export FOAM_ETC="$WM_PROJECT_DIR/etc"
# Tutorials of the openfoam-examples package (partly gzipped: gunzip copies).
export FOAM_TUTORIALS=/usr/share/doc/openfoam-examples/examples
# Open MPI refuses to start as root unless told (mpirun --allow-run-as-root
# does the same for one call).
export OMPI_ALLOW_RUN_AS_ROOT=1
export OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1
# Stop on floating-point errors, as a source build's bashrc does.
export FOAM_SIGFPE=1
