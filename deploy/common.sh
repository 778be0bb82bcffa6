# Shared by the deploy scripts (sourced, not run): paths, the DDS configuration, pid files.
L2F_ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
L2F_BIN="${L2F_BIN:-$L2F_ROOT/build/bin}"
# The network rule: loopback only unless the caller names another configuration
# (deploy/cyclonedds/multihost.xml for actors on other hosts).
if [[ -z "${CYCLONEDDS_URI:-}" ]]; then
  export CYCLONEDDS_URI="file://$L2F_ROOT/deploy/cyclonedds/loopback.xml"
fi

l2f_die() { echo "$(basename "$0"): $*" >&2; exit 2; }

# l2f_start NAME RUN_DIR COMMAND...: starts COMMAND in the background with its output in
# RUN_DIR/logs/NAME.log and its pid in RUN_DIR/pids/NAME.pid.
l2f_start() {
  local name="$1" run_dir="$2"; shift 2
  mkdir -p "$run_dir/logs" "$run_dir/pids"
  local pid_file="$run_dir/pids/$name.pid"
  if [[ -f "$pid_file" ]] && kill -0 "$(cat "$pid_file")" 2>/dev/null; then
    l2f_die "$name is already running (pid $(cat "$pid_file"))"
  fi
  "$@" >>"$run_dir/logs/$name.log" 2>&1 &
  echo $! >"$pid_file"
  echo "started $name (pid $!), log $run_dir/logs/$name.log"
}

# l2f_stop_pid_file FILE [TIMEOUT_S]: SIGTERM, wait, then SIGKILL what is left.
l2f_stop_pid_file() {
  local pid_file="$1" timeout="${2:-30}"
  [[ -f "$pid_file" ]] || return 0
  local pid
  pid="$(cat "$pid_file")"
  if kill -0 "$pid" 2>/dev/null; then
    kill -TERM "$pid" 2>/dev/null || true
    local waited=0
    while kill -0 "$pid" 2>/dev/null && (( waited < timeout * 10 )); do sleep 0.1; waited=$((waited + 1)); done
    if kill -0 "$pid" 2>/dev/null; then
      echo "$(basename "$pid_file" .pid) did not stop in ${timeout} s: SIGKILL" >&2
      kill -KILL "$pid" 2>/dev/null || true
    fi
  fi
  rm -f "$pid_file"
}
