#!/usr/bin/env bash
# Installs what is missing, builds, and runs every test (what CI runs):
#   deploy/test.sh [-- CTEST_ARGUMENTS...]
# e.g. deploy/test.sh -- -R deploy_ for the deploy suites only; --help, --version.
#   deploy/test.sh --sanitize [-- CTEST_ARGUMENTS...]  the suite under AddressSanitizer and
#     UndefinedBehaviorSanitizer, built with clang-14 in build-asan/ (after setup.sh installed the
#     packages; the fuzz targets share that build); a sanitizer report fails the test it happens in
#   deploy/test.sh --fuzz SECONDS  every libFuzzer target for SECONDS each (fuzz/run.sh; clang-14,
#     libclang-rt-14-dev, libfuzzer-14-dev)
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/common.sh"
ctest_args=()
sanitize=0
while [[ $# -gt 0 ]]; do
  case "$1" in
    -h|--help) l2f_help; exit 0 ;;
    --version) l2f_version; exit 0 ;;
    --sanitize) sanitize=1; shift ;;
    --fuzz) [[ $# -ge 2 ]] || l2f_usage_error "--fuzz needs SECONDS"; exec "$L2F_ROOT/fuzz/run.sh" "$2" ;;
    --) shift; ctest_args=("$@"); break ;;
    *) l2f_usage_error "unknown argument '$1' (ctest arguments go after --)" ;;
  esac
done
"$L2F_ROOT/deploy/setup.sh"
jobs="$(nproc 2>/dev/null || echo 2)"
build="$L2F_ROOT/build"
if [[ $sanitize -eq 1 ]]; then
  build="$(l2f_sanitizer_build)"
  echo "test: building the ASan/UBSan suites in $build"
  cmake --build "$build" -j "$jobs" > "$build/build.log" 2>&1 || { grep -m 20 -A5 "error" "$build/build.log"; exit 1; }
  l2f_sanitizer_env
fi
echo "test: running the suites (ctest, $jobs at a time)"
ctest --test-dir "$build" --output-on-failure -j "$jobs" "${ctest_args[@]}"
