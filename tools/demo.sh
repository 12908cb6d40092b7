#!/usr/bin/env bash
# The demo, from nothing: installs the system packages it needs (apt), builds
# bevstruct into a virtual environment with its core dependencies (PyPI), then
# simulates the garage and maps it -> results/demo/ (or the folder given).
#   BEVSTRUCT_VENV  the environment (default .venv; made if absent)
set -euo pipefail
cd "$(dirname "$0")/.."
start=$(date +%s)
echo "[demo] 1/3 system packages (apt)"
BEVSTRUCT_FULL_DEPS=0 bash tools/install_deps.sh
echo "[demo] 2/3 the Python package"
bash tools/setup_venv.sh
echo "[demo] 3/3 simulating the garage and mapping it"
"${BEVSTRUCT_VENV:-.venv}/bin/python" examples/demo.py --out "${1:-results/demo}"
echo "[demo] done in $(( $(date +%s) - start )) s; the bevstruct command is ${BEVSTRUCT_VENV:-.venv}/bin/bevstruct"
