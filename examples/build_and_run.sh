#!/usr/bin/env bash
# The SDK end to end, as a plugin author outside this repository would use it:
#   1. installs the built tree (BUILD, default build/) into a fresh temporary prefix,
#   2. configures and builds examples/ocm_lite against that prefix only (find_package(mocap)),
#   3. runs the installed mocap on examples/ocm_lite/example.json with the example's plugin added
#      (--plugin-dir), 3 frames, and checks the exit status and summary.json.
# Usage: bash examples/build_and_run.sh [BUILD]   (setup.sh test calls it after ctest)
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
build="$(cd "${1:-$here/../build}" && pwd)"
tmp="$(mktemp -d "${TMPDIR:-/tmp}/mocap_sdk.XXXXXX")"
trap 'rm -rf "$tmp"' EXIT
prefix="$tmp/prefix"

cmake --install "$build" --prefix "$prefix" > "$tmp/install.log" || { cat "$tmp/install.log"; exit 1; }
# The example is copied out, so nothing of the source tree is in reach but the prefix.
cp -r "$here/ocm_lite" "$tmp/src"
launcher=()
command -v ccache > /dev/null && launcher=(-DCMAKE_CXX_COMPILER_LAUNCHER=ccache)
cmake -S "$tmp/src" -B "$tmp/example_build" -DCMAKE_BUILD_TYPE=Release \
      -DCMAKE_PREFIX_PATH="$prefix" "${launcher[@]}" > "$tmp/configure.log" 2>&1 \
  || { cat "$tmp/configure.log"; exit 1; }
cmake --build "$tmp/example_build" > "$tmp/build.log" 2>&1 || { cat "$tmp/build.log"; exit 1; }

"$prefix/bin/mocap" --version
# The listing is read whole first: `mocap plugins | grep -q` under pipefail fails when grep stops
# reading at the match while mocap is still writing (SIGPIPE), once the listing passes a buffer.
listing="$("$prefix/bin/mocap" plugins --plugin-dir "$tmp/example_build")"
grep -q "^likelihood ocm_lite$" <<< "$listing" \
  || { echo "build_and_run: mocap plugins does not list ocm_lite" >&2; exit 1; }
# The dataset is synthesized into the working directory: run in the temporary folder.
(cd "$tmp" && MOCAP_PLUGIN_PATH= "$prefix/bin/mocap" run "$tmp/src/example.json" \
   --plugin-dir "$tmp/example_build" --max-frames 3 --out "$tmp/out")
summary="$tmp/out/summary.json"
[ -f "$summary" ] || { echo "build_and_run: no $summary" >&2; exit 1; }
frames="$(python3 -c 'import json,sys; print(json.load(open(sys.argv[1]))["runs"][0]["frames"])' "$summary")"
[ "$frames" = 3 ] || { echo "build_and_run: $frames frames in $summary, expected 3" >&2; exit 1; }
echo "build_and_run: the installed SDK built examples/ocm_lite and ran it on 3 frames"
