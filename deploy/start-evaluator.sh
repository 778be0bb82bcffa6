#!/usr/bin/env bash
# Starts the evaluator in follow mode in the background, at lower CPU priority by default
# (nice 10) so it does not slow training; every 20,000 training steps it evaluates the newest
# policy on the validation starts and keeps the run's best (best_policy.pb).
#   deploy/start-evaluator.sh --run-dir D [--every-steps K] [--nice N] [--domain-id X]
#                             [--secure DIR]
# --secure DIR: DDS Security with the evaluator credentials of DIR
# (deploy/security/make-credentials.sh; default $L2F_SECURE, if set).
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/common.sh"
run_dir="" every=20000 niceness=10 args=()
while [[ $# -gt 0 ]]; do
  case "$1" in
    --run-dir) run_dir="$2"; shift 2 ;;
    --every-steps) every="$2"; shift 2 ;;
    --nice) niceness="$2"; shift 2 ;;
    --domain-id) args+=("$1" "$2"); shift 2 ;;
    --secure) L2F_SECURE="$(l2f_secure_dir "$2" evaluator)"; export L2F_SECURE; shift 2 ;;
    -h|--help) l2f_help; exit 0 ;;
    --version) l2f_version; exit 0 ;;
    *) l2f_usage_error "unknown argument '$1'" ;;
  esac
done
[[ -n "$run_dir" ]] || l2f_usage_error "--run-dir is required"
l2f_start evaluator "$run_dir" l2f_as_role evaluator nice -n "$niceness" "$L2F_BIN/l2f-evaluator" follow --run-dir "$run_dir" \
  --every-steps "$every" "${args[@]}"
