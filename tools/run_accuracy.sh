#!/usr/bin/env bash
# One command for the four-scenario accuracy table and the latency
# breakdown. Builds the extension into build/py-accuracy when `bevstruct` is
# not importable, then runs
#   benchmarks/accuracy_table.py    -> OUT/accuracy/{accuracy_table.md,.csv,runs.csv,accuracy_*.png}
#   benchmarks/latency_breakdown.py -> OUT/latency/{latency.md,.csv,latency_breakdown.png}
# Usage: tools/run_accuracy.sh [OUT_DIR]   (default results/, as each script alone)
# Env: FRAMES (accuracy frames per sequence; 0 = every frame of each trajectory, the default), SEEDS ("0 1 2"), JOBS (2),
#      LAT_FRAMES (latency frames, 60), SKIP_LATENCY=1, SKIP_ACCURACY=1.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
OUT="${1:-$ROOT/results}"
PY="${PYTHON:-.venv/bin/python}"
FRAMES="${FRAMES:-0}"
SEEDS="${SEEDS:-0 1 2}"
JOBS="${JOBS:-2}"
LAT_FRAMES="${LAT_FRAMES:-60}"

if ! "$PY" -c "import bevstruct._core" >/dev/null 2>&1; then
  BUILD="$ROOT/build/py-accuracy"
  PY_ABS="$(command -v "$PY" || true)"
  [ -n "$PY_ABS" ] || { echo "run_accuracy.sh: no Python at '$PY' (set PYTHON=...)" >&2; exit 2; }
  [[ "$PY_ABS" = /* ]] || PY_ABS="$PWD/$PY_ABS"  # CMake wants it absolute
  PKG="$BUILD/pkg"
  cmake -S "$ROOT" -B "$BUILD" -G Ninja -DCMAKE_BUILD_TYPE=Release -DBEVSTRUCT_BUILD_TESTS=OFF \
    -DBEVSTRUCT_BUILD_EXAMPLES=OFF -DBEVSTRUCT_BUILD_BENCHMARKS=OFF \
    -DBEVSTRUCT_BUILD_PYTHON=ON -DPython_EXECUTABLE="$PY_ABS" \
    -DCMAKE_INTERPROCEDURAL_OPTIMIZATION=OFF -DBEVSTRUCT_PYTHON_OUTPUT_DIR="$PKG/bevstruct" >/dev/null
  cmake --build "$BUILD" --target _core -j"${JOBS}"
  # The pure-Python package next to the freshly built extension (never into python/bevstruct/).
  (cd "$ROOT/python" && find bevstruct -name '*.py' -o -name '*.typed' -o -name '*.pyi' -o -name '*.onnx' -o -name '*.yaml' |
     while read -r f; do mkdir -p "$PKG/$(dirname "$f")"; cp "$f" "$PKG/$f"; done)
  export PYTHONPATH="$PKG${PYTHONPATH:+:$PYTHONPATH}"
fi

mkdir -p "$OUT"
if [[ "${SKIP_ACCURACY:-0}" != 1 ]]; then
  # shellcheck disable=SC2086
  "$PY" "$ROOT/benchmarks/accuracy_table.py" --frames "$FRAMES" --seeds $SEEDS --jobs "$JOBS" --out "$OUT/accuracy"
fi
if [[ "${SKIP_LATENCY:-0}" != 1 ]]; then
  "$PY" "$ROOT/benchmarks/latency_breakdown.py" --frames "$LAT_FRAMES" --out "$OUT/latency"
fi
echo "results in $OUT"
