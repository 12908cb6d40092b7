#!/usr/bin/env bash
# Every test, from nothing (Debian 12 or 13, as root): installs its own
# dependencies, then
#   1. an sdist (PyPI `build`), a wheel built from it, installed with every
#      extra into a fresh environment;
#   2. the demo command (tools/demo.sh) in a second fresh environment, which
#      installs that wheel with the core dependencies only;
#   3. ruff and mypy on python/;
#   4. the C++ tests (Release), the C++ examples, the tests under ASan+UBSan,
#      the find_package consumer;
#   5. the libFuzzer smoke;
#   6. pytest against the installed wheel.
# Exit code is non-zero if anything fails.
set -euo pipefail
cd "$(dirname "$0")/.."
export OMP_NUM_THREADS=${OMP_NUM_THREADS:-2}
JOBS=${BEVSTRUCT_JOBS:-2}
T0=$(date +%s)
stage() { echo; echo "== $* ($(( $(date +%s) - T0 )) s)"; }

stage "dependencies (apt)"
bash tools/install_deps.sh

stage "sdist -> wheel, installed with every extra into a fresh environment"
VENV=build/test-venv
rm -rf "$VENV" build/dist
python3 -m venv "$VENV"
"$VENV/bin/python" -m pip install -q -c tools/constraints.txt "build>=1.0"
"$VENV/bin/python" -m build --outdir build/dist . 2>&1 | grep --line-buffered -E '^\* |^Successfully|^ERROR|error:' | sed -u 's/^/[build]   /'
whl=$(ls build/dist/bevstruct-*.whl)
"$VENV/bin/python" -m pip install -c tools/constraints.txt "${whl}[dev,train,sweep,ort,peer,ros,odometry,las,refs]" 2>&1 \
  | grep --line-buffered -E '^Successfully installed|^ERROR' | sed -u 's/^/[pip]   /'

stage "the demo command, in a fresh environment"
# tools/demo.sh as the README runs it, except that its environment installs
# the wheel just built from the sdist instead of compiling the same extension
# from this checkout a second time (BEVSTRUCT_PACKAGE, tools/setup_venv.sh).
rm -rf build/demo-venv build/demo
BEVSTRUCT_VENV=build/demo-venv BEVSTRUCT_PACKAGE="$whl" bash tools/demo.sh build/demo
test -s build/demo/map.json && test -s build/demo/metrics.json

stage "ruff and mypy on python/"
"$VENV/bin/ruff" check python
"$VENV/bin/mypy"

# Warnings fail the build on the compiler they were checked with (GCC 12,
# Debian 12); a newer GCC may add warnings, which it prints without failing.
GCC_MAJOR=$(g++ -dumpversion | cut -d. -f1)
WERROR=OFF; [ "$GCC_MAJOR" = 12 ] && WERROR=ON
echo "g++ $GCC_MAJOR: warnings as errors $WERROR"

stage "C++ tests (Release)"
cmake -S . -B build/release -G Ninja -DCMAKE_BUILD_TYPE=Release -DBEVSTRUCT_WERROR=$WERROR
cmake --build build/release -j "$JOBS"
ctest --test-dir build/release --output-on-failure -j "$JOBS"

stage "C++ examples (Release)"
# kitti_pipeline maps the demo's simulated garage (build/demo/sequence, a
# KITTI-style folder) and must reject a path that is not one with exit code 2;
# custom_dbscan exits 1 if a query policy's labels differ from brute force.
build/release/examples/example_kitti_pipeline build/demo/sequence build/release/examples/map.json
test -s build/release/examples/map.json
rc=0; build/release/examples/example_kitti_pipeline build/demo/no-such-sequence || rc=$?
[ "$rc" = 2 ] || { echo "example_kitti_pipeline: a missing folder gave exit code $rc, not 2"; exit 1; }
build/release/examples/example_custom_dbscan

stage "C++ tests (ASan + UBSan)"
# -O1 -g1 (line tables): the sanitizer-recommended level, and about half the
# compile time of RelWithDebInfo's -O2 -g on these Eigen-heavy test files.
cmake -S . -B build/asan -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DBEVSTRUCT_SANITIZE=ON -DBEVSTRUCT_WERROR=$WERROR \
  -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="-O1 -g1 -DNDEBUG" \
  -DBEVSTRUCT_BUILD_EXAMPLES=OFF -DBEVSTRUCT_BUILD_BENCHMARKS=OFF
cmake --build build/asan -j "$JOBS"
ASAN_OPTIONS=detect_leaks=1:abort_on_error=1 UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 \
  ctest --test-dir build/asan --output-on-failure -j "$JOBS"

stage "fuzz smoke (libFuzzer)"
bash tools/fuzz.sh --smoke

stage "Python tests (the installed wheel)"
# From tests/python's parent, so `import bevstruct` is the installed package, not python/.
"$VENV/bin/python" -m pytest -q -p no:cacheprovider tests/python
stage "all tests passed"
