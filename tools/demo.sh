#!/usr/bin/env bash
# The demo: installs dependencies, builds and installs bevstruct into .venv,
# then runs the pipeline on the bundled default scene and writes results/demo/.
set -euo pipefail
cd "$(dirname "$0")/.."
BEVSTRUCT_FULL_DEPS=${BEVSTRUCT_FULL_DEPS:-0} bash tools/install_deps.sh
bash tools/setup_venv.sh
.venv/bin/python examples/demo.py --out "${1:-results/demo}"
