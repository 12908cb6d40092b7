#!/usr/bin/env bash
# Runs every test: C++ (Release), C++ under ASan+UBSan, the find_package
# consumer, and pytest against the pip-installed package. Installs its own
# dependencies first. Exit code is non-zero if anything fails.
set -euo pipefail
cd "$(dirname "$0")/.."
export OMP_NUM_THREADS=${OMP_NUM_THREADS:-2}
JOBS=${BEVSTRUCT_JOBS:-2}
bash tools/install_deps.sh

echo "== C++ tests (Release) =="
cmake -S . -B build/release -G Ninja -DCMAKE_BUILD_TYPE=Release -DBEVSTRUCT_BUILD_PYTHON=OFF
cmake --build build/release -j "$JOBS"
ctest --test-dir build/release --output-on-failure -j "$JOBS"

echo "== C++ tests (ASan + UBSan) =="
# -O1 -g1 (line tables): the sanitizer-recommended level, and about half the
# compile time of RelWithDebInfo's -O2 -g on these Eigen-heavy test files
# (test_determinism.cpp: 194 s instead of 356 s on this 2-core machine).
cmake -S . -B build/asan -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DBEVSTRUCT_SANITIZE=ON \
  -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="-O1 -g1 -DNDEBUG" \
  -DBEVSTRUCT_BUILD_PYTHON=OFF -DBEVSTRUCT_BUILD_EXAMPLES=OFF -DBEVSTRUCT_BUILD_BENCHMARKS=OFF
cmake --build build/asan -j "$JOBS"
ASAN_OPTIONS=detect_leaks=1:abort_on_error=1 UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 \
  ctest --test-dir build/asan --output-on-failure -j "$JOBS"

# -- fuzz smoke (issue #11, owner: reliability): builds tests/fuzz/ with clang-14
#    libFuzzer + ASan + UBSan and runs each target ~5 s on its seed corpus.
echo "== Fuzz smoke (libFuzzer) =="
bash tools/fuzz.sh --smoke

echo "== Python tests =="
bash tools/setup_venv.sh
.venv/bin/python -m pytest -q tests/python
