#!/usr/bin/env bash
# One-step set-up for a fresh Debian machine (as root, or with sudo):
#   bash setup.sh quickstart   install what is missing, build, run experiments/quickstart.json
#   bash setup.sh test         install what is missing, build, run the whole test suite (ctest) and
#                              build and run the out-of-tree example against an installed SDK
#   bash setup.sh build        install and build only
set -euo pipefail
cd "$(dirname "$0")"

PACKAGES=(build-essential cmake git pkg-config libeigen3-dev libopencv-dev libboost-dev
          libboost-program-options-dev libboost-filesystem-dev nlohmann-json3-dev libceres-dev
          libgtest-dev libbenchmark-dev libtbb-dev libassimp-dev assimp-testmodels clang-format)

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

mode="${1:-quickstart}"
install_missing
build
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
  *) echo "usage: bash setup.sh [quickstart|test|build]" >&2; exit 2 ;;
esac
