#!/usr/bin/env bash
# Creates a virtual environment from the python3 on PATH and pip-installs
# bevstruct into it from this checkout: its dependencies come from PyPI, the
# build (scikit-build-core, pybind11) in pip's isolated build environment.
#
#   bash tools/setup_venv.sh             # the package and its core dependencies
#   bash tools/setup_venv.sh dev,train   # + extras (pyproject.toml)
#
#   BEVSTRUCT_VENV    the environment's folder (default .venv)
#   BEVSTRUCT_PYTHON  the interpreter to make it from (default python3)
#   BEVSTRUCT_PACKAGE what pip installs (default: this checkout, `.`); a wheel's
#                     path installs that wheel instead, with the same extras
# The C++ build folder is build/py/ (kept: a second install recompiles only
# what changed). The full pip log goes to $BEVSTRUCT_VENV/pip-install.log.
set -euo pipefail
cd "$(dirname "$0")/.."
VENV=${BEVSTRUCT_VENV:-.venv}
PY=${BEVSTRUCT_PYTHON:-python3}
EXTRAS=${1:-}
command -v "$PY" >/dev/null || { echo "[setup_venv] no '$PY' on PATH (set BEVSTRUCT_PYTHON)" >&2; exit 1; }
if [ ! -x "$VENV/bin/python" ]; then
  echo "[setup_venv] creating $VENV from $(command -v "$PY") ($("$PY" --version 2>&1))"
  "$PY" -m venv "$VENV"
fi
PKG=${BEVSTRUCT_PACKAGE:-.}
spec=$PKG
[ -n "$EXTRAS" ] && spec="$PKG[$EXTRAS]"
# PyPI's default torch wheel for x86_64 is a multi-GB CUDA build; the
# constraints file pins the CPU build that this project's machines keep.
args=(install -v -c tools/constraints.txt "$spec")
log=$VENV/pip-install.log
echo "[setup_venv] pip ${args[*]} (dependencies, then the C++ extension: a few minutes on 2 cores)"
start=$(date +%s)
set +e
# The progress lines: each dependency, each compiled file, the result.
"$VENV/bin/python" -m pip "${args[@]}" 2>&1 | tee "$log" \
  | grep --line-buffered -E '^Collecting |^ *\[[0-9]+/[0-9]+\] |^Successfully installed|^ERROR|error:' \
  | sed -u -E 's/^ *(\[[0-9]+\/[0-9]+\]) ([A-Za-z]+ [A-Za-z ]*object) .*\/([^/]+\.o)$/  \1 compiling \3/; s/^/[setup_venv]   /'
rc=${PIPESTATUS[0]}
set -e
if [ "$rc" != 0 ]; then
  echo "[setup_venv] pip failed (exit $rc); the last lines of $log:" >&2
  tail -n 40 "$log" >&2
  exit "$rc"
fi
"$VENV/bin/python" -c "import bevstruct; print('[setup_venv] bevstruct', bevstruct.__version__, 'installed in $VENV in $(( $(date +%s) - start )) s')"
