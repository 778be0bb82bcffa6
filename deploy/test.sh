#!/usr/bin/env bash
# Installs what is missing, builds, and runs every test (what CI runs):
#   deploy/test.sh [-- CTEST_ARGUMENTS...]
# e.g. deploy/test.sh -- -R deploy_ for the deploy suites only; --help, --version.
#   deploy/test.sh --sanitize [-- CTEST_ARGUMENTS...]  the suite under AddressSanitizer and
#     UndefinedBehaviorSanitizer, built with clang-14 in build-asan/ (after setup.sh installed the
#     packages; the fuzz targets share that build); a sanitizer report fails the test it happens in
#   deploy/test.sh --sanitize-quick [SECONDS]  what CI runs under the sanitizers: the suites labelled
#     sanitize_quick (tests/CMakeLists.txt says which and why) in build-asan/, then every fuzz
#     target for SECONDS each (default 15)
#   deploy/test.sh --tsan [-- CTEST_ARGUMENTS...]  the suites labelled tsan (tests/CMakeLists.txt)
#     under ThreadSanitizer, built with clang-14 in build-tsan/
#   deploy/test.sh --fuzz SECONDS  every libFuzzer target for SECONDS each (fuzz/run.sh; clang-14,
#     libclang-rt-14-dev, libfuzzer-14-dev)
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/common.sh"
ctest_args=()
mode=plain  # plain, sanitize (whole suite, ASan/UBSan), quick (CI's sanitizer stage) or tsan
while [[ $# -gt 0 ]]; do
  case "$1" in
    -h|--help) l2f_help; exit 0 ;;
    --version) l2f_version; exit 0 ;;
    --sanitize) mode=sanitize; shift ;;
    --tsan) mode=tsan; shift ;;
    --sanitize-quick)
      mode=quick; shift
      fuzz_seconds=15
      if [[ $# -gt 0 && "$1" =~ ^[0-9]+$ ]]; then fuzz_seconds="$1"; shift; fi ;;
    --fuzz) [[ $# -ge 2 ]] || l2f_usage_error "--fuzz needs SECONDS"; exec "$L2F_ROOT/fuzz/run.sh" "$2" ;;
    --) shift; ctest_args=("$@"); break ;;
    *) l2f_usage_error "unknown argument '$1' (ctest arguments go after --)" ;;
  esac
done
"$L2F_ROOT/deploy/setup.sh"
jobs="$(nproc 2>/dev/null || echo 2)"
build="$L2F_ROOT/build"
targets=()
case "$mode" in
  sanitize) build="$(l2f_sanitizer_build)" ;;
  quick)
    build="$(l2f_sanitizer_build)"
    targets=(--target l2f-sanitize-quick)
    ctest_args=(-L sanitize_quick "${ctest_args[@]}") ;;
  tsan)
    build="$(l2f_sanitizer_build thread)"
    targets=(--target l2f-tsan)
    ctest_args=(-L tsan "${ctest_args[@]}") ;;
esac
if [[ "$mode" != plain ]]; then
  echo "test: building the sanitized suites in $build (log: $build/build.log)"
  cmake --build "$build" -j "$jobs" "${targets[@]}" > "$build/build.log" 2>&1 ||
    { grep -m 20 -A5 "error" "$build/build.log"; l2f_die "the sanitizer build failed"; }
  l2f_sanitizer_env
fi
echo "test: running the suites (ctest, $jobs at a time)"
ctest --test-dir "$build" --output-on-failure -j "$jobs" "${ctest_args[@]}"
if [[ "$mode" == quick ]]; then
  echo "test: fuzzing every target for $fuzz_seconds s"
  "$L2F_ROOT/fuzz/run.sh" "$fuzz_seconds"
fi
