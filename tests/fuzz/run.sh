#!/usr/bin/env bash
# Runs every fuzz target of tests/fuzz on its corpus:
#   bash tests/fuzz/run.sh [SECONDS_PER_TARGET] [--merge] [TARGET...]
# Builds the targets first (configuring $MOCAP_FUZZ_BUILD, default build-asan, with clang and
# MOCAP_FUZZ=ON when it has no CMakeCache.txt). Each target starts from a copy of its committed
# corpus (tests/fuzz/corpus/<target>/) in $MOCAP_FUZZ_OUT/<target>/corpus, default
# <build>/fuzz-out, so the repository is left as it is; --merge adds the new inputs that reach
# new code to the committed corpus afterwards (libFuzzer -merge=1: coverage-increasing only).
# Crashing inputs go to $MOCAP_FUZZ_OUT/<target>/crashes/ (named in the output); the exit status
# is 1 when any target crashed, leaked, ran out of memory or timed out.
set -uo pipefail
cd "$(dirname "$0")/../.."

seconds=60
merge=0
targets=()
for arg in "$@"; do
  case "$arg" in
    --merge) merge=1 ;;
    [0-9]*) seconds="$arg" ;;
    fuzz_*) targets+=("$arg") ;;
    *) echo "usage: bash tests/fuzz/run.sh [SECONDS_PER_TARGET] [--merge] [TARGET...]" >&2; exit 2 ;;
  esac
done
[ ${#targets[@]} -gt 0 ] ||
  targets=(fuzz_manifest fuzz_set fuzz_cal fuzz_sequence_csv fuzz_bvh fuzz_c3d fuzz_calibration_yaml)

build="${MOCAP_FUZZ_BUILD:-build-asan}"
out="${MOCAP_FUZZ_OUT:-$build/fuzz-out}"
if [ ! -f "$build/CMakeCache.txt" ]; then
  launcher=()
  command -v ccache > /dev/null && launcher=(-DCMAKE_CXX_COMPILER_LAUNCHER=ccache)
  cmake -S . -B "$build" -DCMAKE_BUILD_TYPE=Release -DCMAKE_CXX_COMPILER=clang++ \
    -DCMAKE_CXX_FLAGS_RELEASE="-O1 -gline-tables-only -DNDEBUG" \
    -DMOCAP_FUZZ=ON "${launcher[@]}" > "$build.log" 2>&1 || { cat "$build.log"; exit 1; }
fi
cmake --build "$build" -j2 --target mocap_fuzzers >> "$build.log" 2>&1 ||
  { tail -n 60 "$build.log"; echo "fuzz: build failed (log: $build.log)" >&2; exit 1; }

# Errors stop the run with a stack; leaks are findings too (libFuzzer checks them per input).
export ASAN_OPTIONS="${ASAN_OPTIONS:-detect_leaks=1:halt_on_error=1}"
export UBSAN_OPTIONS="${UBSAN_OPTIONS:-halt_on_error=1:print_stacktrace=1}"

failed=0
printf '%-18s %10s %8s %14s  %s\n' target execs exec/s corpus result
for t in "${targets[@]}"; do
  # BVH clips are larger than the other inputs: a few real ones run to tens of kilobytes.
  max_len=65536
  [ "$t" = fuzz_bvh ] && max_len=262144
  dir="$out/$t"
  rm -rf "$dir/corpus"
  mkdir -p "$dir/corpus" "$dir/crashes"
  cp -r "tests/fuzz/corpus/$t/." "$dir/corpus/"
  "$build/fuzz/$t" -max_total_time="$seconds" -max_len="$max_len" -rss_limit_mb=2048 \
    -timeout=10 -print_final_stats=1 -artifact_prefix="$dir/crashes/" "$dir/corpus" \
    > "$dir/log" 2>&1 &
  pid=$!
  wait "$pid"
  rc=$?
  rm -rf "/dev/shm/mocap_fuzz_$pid"  # what a crashed process leaves of its scratch folder
  execs=$(sed -n 's/^stat::number_of_executed_units: *//p' "$dir/log" | tail -n 1)
  rate=$(sed -n 's/^stat::average_exec_per_sec: *//p' "$dir/log" | tail -n 1)
  files=$(find "$dir/corpus" -type f | wc -l)
  kb=$(du -sk --apparent-size "$dir/corpus" | cut -f1)
  if [ "$rc" -eq 0 ]; then
    result=ok
  else
    failed=1
    artifact=$(sed -n 's/.*Test unit written to \(.*\)$/\1/p' "$dir/log" | tail -n 1)
    result="CRASH (exit $rc): ${artifact:-no input saved}; log $dir/log"
  fi
  printf '%-18s %10s %8s %14s  %s\n' "$t" "${execs:-?}" "${rate:-?}" "$files/${kb}KB" "$result"
  if [ "$merge" -eq 1 ] && [ "$rc" -eq 0 ]; then
    "$build/fuzz/$t" -merge=1 -max_len="$max_len" -rss_limit_mb=2048 -timeout=10 \
      "tests/fuzz/corpus/$t" "$dir/corpus" > "$dir/merge.log" 2>&1 ||
      { echo "fuzz: merge failed for $t (log: $dir/merge.log)" >&2; failed=1; }
  fi
done
exit "$failed"
