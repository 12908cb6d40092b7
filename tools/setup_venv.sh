#!/usr/bin/env bash
# Creates .venv from Debian's /usr/bin/python3 (it sees Debian's numpy, torch, ...)
# and installs bevstruct into it offline. The pyenv python3 on PATH is not used.
set -euo pipefail
cd "$(dirname "$0")/.."
VENV=${BEVSTRUCT_VENV:-.venv}
if [ ! -x "$VENV/bin/python" ]; then
  /usr/bin/python3 -m venv --system-site-packages "$VENV"
fi
"$VENV/bin/python" -m pip install --no-build-isolation --no-index --no-deps -q .
# A Jupyter kernel that runs this venv's Python (tests/python/test_notebooks.py executes notebooks/ with it).
# python3-ipykernel comes with the full dependency set only (the demo skips it).
if "$VENV/bin/python" -c "import ipykernel" 2>/dev/null; then
  "$VENV/bin/python" -m ipykernel install --sys-prefix --name python3 --display-name "Python 3 (bevstruct)" >/dev/null
fi
"$VENV/bin/python" -c "import bevstruct; print('[setup_venv] bevstruct', bevstruct.__version__, 'installed in $VENV')"
