#!/usr/bin/env bash
# Runs every libFuzzer target for a time box each and keeps what it finds in the corpus.
#   fuzz/run.sh [SECONDS]     # default 60 s per target (CI: fuzz/run.sh 20)
# Builds in build-asan/ with clang 14, ASan and UBSan (Debian: clang-14, libclang-rt-14-dev,
# libfuzzer-14-dev), the build deploy/test.sh --sanitize tests. The corpus lives in fuzz/corpus/<target>/ (seeded from real data by
# l2f-fuzz-make-seeds when empty); new inputs that add coverage are merged back into it, so
# commit fuzz/corpus after a longer run (e.g. fuzz/run.sh 3600). A finding (crash, leak,
# timeout, sanitizer report) leaves its input in build-asan/findings/<target>/ and makes the
# script exit 1 after the remaining targets ran.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
seconds="${1:-60}"
case "$seconds" in
  -h|--help) sed -n '2,9p' "$0"; exit 0 ;;
  --version) echo "run.sh $(cat VERSION) (commit $(git rev-parse --short=12 HEAD 2>/dev/null || echo unknown))"; exit 0 ;;
  *[!0-9]*|"") echo "run.sh: '$seconds' is not a number of seconds (see --help)" >&2; exit 2 ;;
esac
source deploy/common.sh
build="$(l2f_sanitizer_build)"
targets=$(cd fuzz && ls fuzz_*.cpp | sed 's/\.cpp$//')
# shellcheck disable=SC2086
cmake --build "$build" -j "$(nproc)" --target l2f-fuzz-make-seeds $targets >/dev/null
seeds=$(mktemp -d)
trap 'rm -rf "$seeds"' EXIT
"$build/bin/l2f-fuzz-make-seeds" "$seeds"
failed=0
l2f_sanitizer_env
# A fuzz target owns its process: leaks in the parsers are findings.
export ASAN_OPTIONS="${ASAN_OPTIONS/detect_leaks=0/detect_leaks=1}"
for target in $targets; do
  corpus="fuzz/corpus/$target"
  findings="$build/findings/$target"
  mkdir -p "$corpus" "$findings"
  [ -d "$seeds/$target" ] && cp -n "$seeds/$target"/* "$corpus"/ 2>/dev/null || true
  new=$(mktemp -d)
  echo "== $target: ${seconds} s"
  if "$build/bin/$target" -max_total_time="$seconds" -timeout=10 -rss_limit_mb=2048 -max_len=65536 \
      -artifact_prefix="$findings/" -print_final_stats=1 "$new" "$corpus" >"$findings/log.txt" 2>&1; then
    grep -E "^stat::number_of_executed_units|^#[0-9]+.*DONE" "$findings/log.txt" | tail -2 || true
  else
    echo "FINDING in $target (input and log in $findings):"
    tail -40 "$findings/log.txt"
    failed=1
  fi
  # Keep only inputs that add coverage.
  "$build/bin/$target" -merge=1 "$corpus" "$new" >/dev/null 2>&1 || true
  rm -rf "$new"
done
exit "$failed"
