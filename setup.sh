#!/usr/bin/env bash
# One-step set-up for a fresh Debian machine (as root, or with sudo):
#   bash setup.sh quickstart   install what is missing, build, run experiments/quickstart.json
#   bash setup.sh test         install what is missing, build, run the whole test suite (ctest) and
#                              build and run the out-of-tree example against an installed SDK
#   bash setup.sh build        install and build only
#   bash setup.sh sanitize     install clang too, build everything with ASan+UBSan in build-asan,
#                              run the whole test suite under it and each fuzz target for 20 s
set -euo pipefail
cd "$(dirname "$0")"

PACKAGES=(build-essential cmake git pkg-config libeigen3-dev libopencv-dev libboost-dev
          libboost-program-options-dev libboost-filesystem-dev nlohmann-json3-dev libceres-dev
          libgtest-dev libbenchmark-dev libtbb-dev libassimp-dev assimp-testmodels clang-format)
# The sanitizer build and the fuzzers: clang with its sanitizer and libFuzzer runtimes.
[ "${1:-}" = sanitize ] && PACKAGES+=(clang libclang-rt-14-dev)

install_missing() {
  local missing=()
  for p in "${PACKAGES[@]}"; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
  done
  if [ ${#missing[@]} -gt 0 ]; then
    echo "setup: installing ${missing[*]}"
    local sudo=""
    [ "$(id -u)" -eq 0 ] || sudo="sudo"
    $sudo apt-get update -qq
    DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq --no-install-recommends "${missing[@]}"
  fi
}

build() {
  cmake -S . -B build -DCMAKE_BUILD_TYPE=Release > build.log 2>&1 || { cat build.log; exit 1; }
  cmake --build build -j2 >> build.log 2>&1 || { tail -n 60 build.log; exit 1; }
  echo "setup: built build/bin/mocap and build/plugins/ (log: build.log)"
}

# ASan+UBSan (and the fuzzers' coverage) on every library, plugin and test: a build of its own.
sanitize() {
  local launcher=()
  command -v ccache > /dev/null && launcher=(-DCMAKE_CXX_COMPILER_LAUNCHER=ccache)
  cmake -S . -B build-asan -DCMAKE_BUILD_TYPE=Release -DCMAKE_CXX_COMPILER=clang++ \
    -DCMAKE_CXX_FLAGS_RELEASE="-O1 -gline-tables-only -DNDEBUG" \
    -DMOCAP_FUZZ=ON "${launcher[@]}" > build-asan.log 2>&1 || { cat build-asan.log; exit 1; }
  cmake --build build-asan -j2 >> build-asan.log 2>&1 || { tail -n 60 build-asan.log; exit 1; }
  echo "setup: built build-asan/ (log: build-asan.log)"
  # The first error stops the process with a stack; leaks are errors (LeakSanitizer at exit).
  export ASAN_OPTIONS=detect_leaks=1:halt_on_error=1:strict_init_order=1
  export UBSAN_OPTIONS=halt_on_error=1:print_stacktrace=1
  ctest --test-dir build-asan --output-on-failure -j2 --timeout 1800
  bash tests/fuzz/run.sh 20
}

mode="${1:-quickstart}"
install_missing
[ "$mode" = sanitize ] || build
case "$mode" in
  quickstart) build/bin/mocap run experiments/quickstart.json ;;
  test)
    # Formatting is part of the suite: every C++ file as the project's .clang-format has it.
    git ls-files '*.cc' '*.h' | xargs clang-format --dry-run --Werror ||
      { echo "setup: run clang-format -i on the files above" >&2; exit 1; }
    ctest --test-dir build --output-on-failure -j2 --timeout 900
    # The SDK: install into a temporary prefix, build examples/ocm_lite against it, run it. Here
    # rather than in ctest: it needs the whole tree built and installs it, which `ctest -R` runs
    # of a few tests should not pay for.
    bash examples/build_and_run.sh build ;;
  build) ;;
  sanitize) sanitize ;;
  *) echo "usage: bash setup.sh [quickstart|test|build|sanitize]" >&2; exit 2 ;;
esac
