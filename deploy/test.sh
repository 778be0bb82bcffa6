#!/usr/bin/env bash
# Installs what is missing, builds, and runs every test (what CI runs):
#   deploy/test.sh [-- CTEST_ARGUMENTS...]
# e.g. deploy/test.sh -- -R deploy_ for the deploy suites only; --help, --version.
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/common.sh"
ctest_args=()
while [[ $# -gt 0 ]]; do
  case "$1" in
    -h|--help) l2f_help; exit 0 ;;
    --version) l2f_version; exit 0 ;;
    --) shift; ctest_args=("$@"); break ;;
    *) l2f_usage_error "unknown argument '$1' (ctest arguments go after --)" ;;
  esac
done
"$L2F_ROOT/deploy/setup.sh"
jobs="$(nproc 2>/dev/null || echo 2)"
echo "test: running the suites (ctest, $jobs at a time)"
ctest --test-dir "$L2F_ROOT/build" --output-on-failure -j "$jobs" "${ctest_args[@]}"
