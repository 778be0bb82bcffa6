# Shared by the deploy scripts (sourced, not run): paths, the DDS configuration, pid files.
L2F_ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
L2F_BIN="${L2F_BIN:-$L2F_ROOT/build/bin}"
# The network rule: loopback only unless the caller names another configuration
# (deploy/cyclonedds/multihost.xml for actors on other hosts).
if [[ -z "${CYCLONEDDS_URI:-}" ]]; then
  export CYCLONEDDS_URI="file://$L2F_ROOT/deploy/cyclonedds/loopback.xml"
fi

# Exit statuses of every l2f script, as of every l2f binary: 0 success, 2 a usage error (a bad
# flag or value), 1 a runtime failure.
l2f_usage_error() { echo "$(basename "$0"): $* (see --help)" >&2; exit 2; }
l2f_die() { echo "$(basename "$0"): $*" >&2; exit 1; }

# No script ever exits non-zero silently: a failing command that set -e would end the script on
# is named with its file, line and status. The trap is inherited by functions and subshells (-E).
l2f_on_error() {
  echo "$(basename "$0"): '$3' failed with exit status $1 (${4##*/} line $2)" >&2
}
set -E
trap 'l2f_on_error $? $LINENO "$BASH_COMMAND" "${BASH_SOURCE[0]}"' ERR

# The comment block after the shebang of the calling script: its --help.
l2f_help() { sed -n '2,/^[^#]/{/^#/{s/^# \{0,1\}//;p}}' "$0"; }
# --version of every script: the project version (VERSION) and the commit of the checkout.
l2f_version() {
  local commit
  commit="$(git -C "$L2F_ROOT" rev-parse --short=12 HEAD 2>/dev/null || true)"
  echo "$(basename "$0") $(cat "$L2F_ROOT/VERSION") (commit ${commit:-unknown})"
}

# l2f_alive PID: the process runs. An exited process whose parent has not reaped it yet (a
# zombie) does not: processes started by start-*.sh are orphans once the script returns, and an
# init that reaps late (some containers' and VMs') would otherwise make every stop wait for it
# (1.3 s at the end of each deploy/train.sh run on such a machine).
l2f_alive() {
  kill -0 "$1" 2>/dev/null || return 1
  local stat
  stat="$(cat "/proc/$1/stat" 2>/dev/null)" || return 0
  stat="${stat##*) }"
  [[ "${stat%% *}" != Z ]]
}

# l2f_start NAME RUN_DIR COMMAND...: starts COMMAND in the background with its output in
# RUN_DIR/logs/NAME.log and its pid in RUN_DIR/pids/NAME.pid.
l2f_start() {
  local name="$1" run_dir="$2"; shift 2
  mkdir -p "$run_dir/logs" "$run_dir/pids"
  local pid_file="$run_dir/pids/$name.pid"
  if [[ -f "$pid_file" ]] && l2f_alive "$(cat "$pid_file")"; then
    l2f_die "$name is already running (pid $(cat "$pid_file"))"
  fi
  "$@" >>"$run_dir/logs/$name.log" 2>&1 &
  echo $! >"$pid_file"
  echo "started $name (pid $!), log $run_dir/logs/$name.log"
}

# l2f_stop_pid_files TIMEOUT_S FILE...: SIGTERM to every process at once, wait for all of them
# (each shuts down on its own, so the wait is the slowest one's, not the sum), then SIGKILL what
# is left after TIMEOUT_S.
l2f_stop_pid_files() {
  local timeout="$1"; shift
  local f pid pids=() files=()
  for f in "$@"; do
    [[ -f "$f" ]] || continue
    pid="$(cat "$f")"
    if l2f_alive "$pid"; then
      kill -TERM "$pid" 2>/dev/null || true
      pids+=("$pid")
      files+=("$f")
    else
      rm -f "$f"
    fi
  done
  local waited=0 alive i
  while :; do
    alive=0
    for pid in "${pids[@]}"; do l2f_alive "$pid" && alive=$((alive + 1)); done
    (( alive == 0 || waited >= timeout * 20 )) && break
    sleep 0.05
    waited=$((waited + 1))
  done
  for i in "${!pids[@]}"; do
    if l2f_alive "${pids[$i]}"; then
      echo "$(basename "${files[$i]}" .pid) did not stop in ${timeout} s: SIGKILL" >&2
      kill -KILL "${pids[$i]}" 2>/dev/null || true
    fi
    rm -f "${files[$i]}"
  done
}

# DDS Security (deploy/security/README.md). L2F_SECURE names a credentials folder made by
# deploy/security/make-credentials.sh; the scripts' --secure DIR sets it (and exports it, so
# the start scripts one script calls inherit it). Unset: no security, as before.
# l2f_secure_dir DIR ROLE...: DIR as an absolute path, after checking it holds the credentials
# of every ROLE.
l2f_secure_dir() {
  local dir="$1" role; shift
  [[ -d "$dir" ]] || l2f_usage_error "--secure: no credentials folder '$dir' (make one with deploy/security/make-credentials.sh --out $dir)"
  dir="$(cd "$dir" && pwd)"
  for role in "$@"; do
    [[ -f "$dir/$role/security.xml" ]] || l2f_usage_error "--secure: '$dir' has no $role/security.xml (deploy/security/make-credentials.sh --out $dir)"
  done
  echo "$dir"
}
# l2f_as_role ROLE COMMAND...: runs COMMAND in place of the shell (exec, so a pid recorded
# for it stays COMMAND's) with ROLE's credentials appended to the network configuration in
# CYCLONEDDS_URI when L2F_SECURE is set, or unchanged otherwise.
l2f_as_role() {
  local role="$1"; shift
  if [[ -n "${L2F_SECURE:-}" ]]; then
    local dir
    dir="$(l2f_secure_dir "$L2F_SECURE" "$role")" || exit 2
    CYCLONEDDS_URI="$CYCLONEDDS_URI,file://$dir/$role/security.xml" exec "$@"
  fi
  exec "$@"
}

# The sanitizer build (deploy/test.sh --sanitize, fuzz/run.sh): one clang-14 build in
# build-asan/ with AddressSanitizer and UndefinedBehaviorSanitizer, the test suites and the
# libFuzzer targets (every library carries libFuzzer's coverage instrumentation, which costs the
# suites little). -O1 -g1: readable reports with line numbers, a quicker build; neither the
# parsers nor the tests' short trainings need more.
# l2f_sanitizer_build [thread]: configures it when needed and prints its path. With "thread",
# the ThreadSanitizer build instead (build-tsan/, no fuzz targets: libFuzzer needs ASan's).
l2f_sanitizer_build() {
  local build="$L2F_ROOT/build-asan" sanitize="address,undefined" fuzz=ON
  if [[ "${1:-}" == thread ]]; then build="$L2F_ROOT/build-tsan" sanitize=thread fuzz=OFF; fi
  command -v clang++-14 >/dev/null || l2f_die "the sanitizer builds need clang-14 (deploy/setup.sh installs it)"
  if [[ ! -f "$build/CMakeCache.txt" ]] || ! grep -q '^CMAKE_CXX_COMPILER:.*clang++-14' "$build/CMakeCache.txt"; then
    rm -rf "$build"
    mkdir -p "$build"
    # shellcheck disable=SC2086
    CC=clang-14 CXX=clang++-14 cmake -S "$L2F_ROOT" -B "$build" -G Ninja -DCMAKE_BUILD_TYPE=Sanitize \
      -DCMAKE_CXX_FLAGS_SANITIZE="-O1 -g1" -DCMAKE_C_FLAGS_SANITIZE="-O1 -g1" -DL2F_NATIVE=OFF \
      -DL2F_SANITIZE="$sanitize" -DL2F_BUILD_FUZZ="$fuzz" -DL2F_BUILD_TESTS=ON -DL2F_BUILD_BENCH=OFF \
      ${L2F_CMAKE_ARGS:-} > "$build/cmake.log" 2>&1 || { cat "$build/cmake.log" >&2; l2f_die "configuring $build failed"; }
  fi
  echo "$build"
}
# l2f_sanitizer_env: what the sanitized processes (and the children of multi-process tests, who
# inherit it) run with. Leaks are not checked: l2f-learner's documented exit without DDS
# teardown and Cyclone's exit-time allocations are not defects.
l2f_sanitizer_env() {
  export ASAN_OPTIONS="detect_leaks=0:abort_on_error=1:strict_string_checks=1"
  export UBSAN_OPTIONS="halt_on_error=1:print_stacktrace=1"
  export TSAN_OPTIONS="halt_on_error=1:second_deadlock_stack=1:suppressions=$L2F_ROOT/deploy/tsan.supp"
}
