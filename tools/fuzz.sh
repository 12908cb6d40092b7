#!/usr/bin/env bash
# Builds the libFuzzer targets of tests/fuzz/ with Debian's clang++
# (-fsanitize=fuzzer,address,undefined -O1) and runs each one.
#
#   bash tools/fuzz.sh --smoke            # build all, ~5 s per target (test.sh stage)
#   bash tools/fuzz.sh --time 600 [T...]  # longer run of the named targets (default all)
#   bash tools/fuzz.sh --runs 10000000 T  # until N executions
#   bash tools/fuzz.sh --build-only
#   --max-len N: longest input libFuzzer makes (default 65536); smaller inputs
#                run faster (e.g. 4096 for the JSON readers' long run)
#   --no-rebuild: run existing binaries even if headers changed since
#   --ubsan-only: build -O2 with UBSan but without ASan into build/fuzz-ubsan
#                 (≈ 1.5-2x the executions per second; for 10 M-execution long
#                 runs, next to the ASan smoke and the ASan test suite)
#   --fuzzer-flag F: pass F to libFuzzer (repeatable), e.g. -entropic=0, or
#                 -fork=2 (a worker per core; executions are summed over the jobs)
#   --no-trace-cmp: build without -fsanitize-coverage=trace-cmp (into
#                 $OUT-nocmp): no comparison-guided mutations, but ≈ 1.9x the
#                 executions per second of fuzz_pipeline (its hooks took 37 % of
#                 the time); for a long run on a corpus grown with them
#   --jobs N:     N independent libFuzzer processes on the shared corpus
#                 (libFuzzer's -jobs=N -workers=N; each reloads the others' new
#                 inputs); --runs is the total, split evenly; logs go to
#                 $OUT/jobs-<target>/fuzz-<k>.log and the executions are summed.
#                 Unlike -fork, no process reloads the whole corpus per job
#                 (-fork=2 ran fuzz_pipeline at only ~1.1x one process)
#   A long run must not be paused (SIGSTOP): -timeout is wall-clock, so the
#   unit running at the pause reports a spurious timeout on resume.
#
# Seeds: tests/fuzz/corpus/<target>/ (read only); new inputs go to
# build/fuzz/corpus/<target>/ and crashes to build/fuzz/artifacts/. Prints one
# line per target: executions, exec/s, coverage. Exit status non-zero when a
# target crashes, leaks or trips a sanitizer.
set -euo pipefail
cd "$(dirname "$0")/.."

MODE=smoke
SECONDS_PER_TARGET=5
RUNS=0
NO_REBUILD=0
MAX_LEN=65536
UBSAN_ONLY=0
JOBS_RUN=1
NO_TRACE_CMP=0
EXTRA=()
TARGETS=()
while (($#)); do
  case "$1" in
    --smoke) MODE=smoke; SECONDS_PER_TARGET=${BEVSTRUCT_FUZZ_SECONDS:-5}; shift ;;
    --time) MODE=long; SECONDS_PER_TARGET=$2; shift 2 ;;
    --runs) MODE=long; RUNS=$2; SECONDS_PER_TARGET=0; shift 2 ;;
    --build-only) MODE=build; shift ;;
    --no-rebuild) NO_REBUILD=1; shift ;;
    --max-len) MAX_LEN=$2; shift 2 ;;
    --ubsan-only) UBSAN_ONLY=1; shift ;;
    --fuzzer-flag) EXTRA+=("$2"); shift 2 ;;
    --jobs) JOBS_RUN=$2; shift 2 ;;
    --no-trace-cmp) NO_TRACE_CMP=1; shift ;;
    -h|--help) sed -n 2,30p "$0"; exit 0 ;;
    *) TARGETS+=("$1"); shift ;;
  esac
done

# Debian's unversioned clang (14 on Debian 12, 19 on Debian 13) with its
# libFuzzer runtime (libclang-rt-dev); tools/install_deps.sh installs both.
CXX=${BEVSTRUCT_FUZZ_CXX:-clang++}
if ! command -v "$CXX" >/dev/null; then
  echo "fuzz.sh: $CXX not found (apt-get install clang libclang-rt-dev)" >&2
  exit 1
fi
if ((${#TARGETS[@]} == 0)); then
  for f in tests/fuzz/fuzz_*.cpp; do TARGETS+=("$(basename "$f" .cpp)"); done
fi

OUT=build/fuzz
SAN=(-O1 -fsanitize=fuzzer,address,undefined)
if ((UBSAN_ONLY)); then OUT=build/fuzz-ubsan; SAN=(-O2 -fsanitize=fuzzer,undefined); fi
if ((NO_TRACE_CMP)); then
  OUT=$OUT-nocmp; SAN+=(-fno-sanitize-coverage=trace-cmp)
  # the corpus grown with the comparison hooks is where the long run starts
  for t in "${TARGETS[@]}"; do
    if [[ -d ${OUT%-nocmp}/corpus/$t && ! -d $OUT/corpus/$t ]]; then
      mkdir -p "$OUT/corpus"
      cp -r "${OUT%-nocmp}/corpus/$t" "$OUT/corpus/$t"
    fi
  done
fi
mkdir -p "$OUT/artifacts"
FLAGS=(-std=c++20 "${SAN[@]}" -gline-tables-only -fno-sanitize-recover=undefined
       -fno-omit-frame-pointer -Iinclude -isystem /usr/include/eigen3 -isystem /usr/include/opencv4)
LIBS=$(pkg-config --libs opencv4)

# Build, BEVSTRUCT_JOBS (2) at a time, only what changed: a target is rebuilt
# when its source or any header is newer than its binary.
JOBS=${BEVSTRUCT_JOBS:-2}
build_one() {
  local t=$1 src=tests/fuzz/$1.cpp bin=$OUT/$1
  [[ -f $src ]] || { echo "fuzz.sh: no $src" >&2; return 1; }
  if [[ ! -x $bin ]] || { ((NO_REBUILD == 0)) && [[ -n $(find "$src" tests/fuzz/fuzz_common.hpp include -newer "$bin" -print -quit) ]]; }; then
    echo "== build $t"
    # shellcheck disable=SC2086
    "$CXX" "${FLAGS[@]}" "$src" -o "$bin.tmp" $LIBS >"$OUT/$t.build.log" 2>&1 \
      || { cat "$OUT/$t.build.log" >&2; echo "fuzz.sh: build of $t failed" >&2; return 1; }
    mv "$bin.tmp" "$bin"
  fi
}
pids=()
build_failed=0
for t in "${TARGETS[@]}"; do
  build_one "$t" &
  pids+=($!)
  if ((${#pids[@]} >= JOBS)); then wait "${pids[0]}" || build_failed=1; pids=("${pids[@]:1}"); fi
done
for p in "${pids[@]}"; do wait "$p" || build_failed=1; done
((build_failed == 0)) || exit 1
[[ $MODE == build ]] && exit 0

# Run.
export ASAN_OPTIONS=${ASAN_OPTIONS:-detect_leaks=1:abort_on_error=1}
export UBSAN_OPTIONS=${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1}
status=0
for t in "${TARGETS[@]}"; do
  seeds=tests/fuzz/corpus/$t
  work=$OUT/corpus/$t
  mkdir -p "$work" "$seeds"
  args=(-print_final_stats=1 -timeout=10 -rss_limit_mb=2048 -max_len="$MAX_LEN" -artifact_prefix="$OUT/artifacts/$t-"
        ${EXTRA[@]+"${EXTRA[@]}"})
  ((SECONDS_PER_TARGET > 0)) && args+=(-max_total_time="$SECONDS_PER_TARGET")
  ((RUNS > 0)) && args+=(-runs="$RUNS")
  log=$OUT/$t.log
  if ((JOBS_RUN > 1)); then
    # Independent processes: absolute paths, since libFuzzer writes fuzz-<k>.log into the working directory.
    jobdir=$PWD/$OUT/jobs-$t
    rm -rf "$jobdir"; mkdir -p "$jobdir"
    jargs=(-print_final_stats=1 -timeout=10 -rss_limit_mb=2048 -max_len="$MAX_LEN"
           -artifact_prefix="$PWD/$OUT/artifacts/$t-" ${EXTRA[@]+"${EXTRA[@]}"} -jobs="$JOBS_RUN" -workers="$JOBS_RUN")
    ((SECONDS_PER_TARGET > 0)) && jargs+=(-max_total_time="$SECONDS_PER_TARGET")
    ((RUNS > 0)) && jargs+=(-runs=$(((RUNS + JOBS_RUN - 1) / JOBS_RUN)))
    (cd "$jobdir" && "$OLDPWD/$OUT/$t" "${jargs[@]}" "$OLDPWD/$work" "$OLDPWD/$seeds") >"$log" 2>&1 || true
    ok=1 execs=0 rate=0
    for ((k = 0; k < JOBS_RUN; ++k)); do
      jl=$jobdir/fuzz-$k.log
      e=$(grep -o 'stat::number_of_executed_units: *[0-9]*' "$jl" 2>/dev/null | grep -o '[0-9]*$' || true)
      r=$(grep -o 'stat::average_exec_per_sec: *[0-9]*' "$jl" 2>/dev/null | grep -o '[0-9]*$' || true)
      if [[ -z $e ]] || grep -qE 'ERROR: |runtime error|deadly signal' "$jl"; then ok=0; else execs=$((execs + e)) rate=$((rate + r)); fi
    done
    cov=$(grep -ho 'cov: [0-9]*' "$jobdir"/fuzz-*.log | sort -t' ' -k2 -n | tail -n 1 || true)
    if ((ok)); then
      printf '%-22s ok   %10s execs  %7s exec/s  %s  (%d jobs, %s)\n' "$t" "$execs" "$rate" "$cov" "$JOBS_RUN" "$jobdir"
    else
      status=1
      printf '%-22s FAIL (see %s/fuzz-*.log)\n' "$t" "$jobdir"
      grep -hE 'ERROR|SUMMARY|runtime error|deadly signal|Test unit written' "$jobdir"/fuzz-*.log | head -n 8 || true
    fi
    continue
  fi
  if "$OUT/$t" "${args[@]}" "$work" "$seeds" >"$log" 2>&1; then
    execs=$(grep -o 'stat::number_of_executed_units: *[0-9]*' "$log" | grep -o '[0-9]*$' ||
            grep -o '^#[0-9]*: cov' "$log" | tail -n 1 | grep -o '[0-9]\+' || echo '?')  # fork mode: the last total
    rate=$(grep -o 'stat::average_exec_per_sec: *[0-9]*' "$log" | grep -o '[0-9]*$' || echo '?')
    cov=$(grep -o 'cov: [0-9]*' "$log" | tail -n 1 || true)
    printf '%-22s ok   %10s execs  %7s exec/s  %s\n' "$t" "$execs" "$rate" "$cov"
  else
    status=1
    printf '%-22s FAIL (see %s)\n' "$t" "$log"
    grep -E 'ERROR|SUMMARY|runtime error|deadly signal|Test unit written' "$log" | head -n 8 || true
  fi
done
exit $status
