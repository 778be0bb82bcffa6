#!/usr/bin/env bash
# Stops what the start scripts started for a run (by their recorded process ids): actors,
# evaluator and followers first (all at once), the learner last so it checkpoints after the final
# data.
#   deploy/stop.sh --run-dir D [--timeout S]
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/common.sh"
run_dir="" timeout=60
while [[ $# -gt 0 ]]; do
  case "$1" in
    --run-dir) run_dir="$2"; shift 2 ;;
    --timeout) timeout="$2"; shift 2 ;;
    -h|--help) l2f_help; exit 0 ;;
    --version) l2f_version; exit 0 ;;
    *) l2f_usage_error "unknown argument '$1'" ;;
  esac
done
[[ -n "$run_dir" ]] || l2f_usage_error "--run-dir is required"
[[ -d "$run_dir/pids" ]] || { echo "nothing running for $run_dir"; exit 0; }
shopt -s nullglob
l2f_stop_pid_files "$timeout" "$run_dir"/pids/actor-*.pid "$run_dir"/pids/evaluator.pid "$run_dir"/pids/monitor*.pid \
  "$run_dir"/pids/follower-*.pid
l2f_stop_pid_files "$timeout" "$run_dir/pids/learner.pid"
echo "stopped $run_dir"
