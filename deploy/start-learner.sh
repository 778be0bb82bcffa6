#!/usr/bin/env bash
# Starts the learner in the background.
#   deploy/start-learner.sh --run-dir D [--config F] [--steps N] [--seed S] [--domain-id X] [--resume]
#                           [--secure DIR]
# The DDS configuration comes from CYCLONEDDS_URI (default deploy/cyclonedds/loopback.xml).
# --secure DIR: DDS Security with the learner credentials of DIR (deploy/security/make-credentials.sh;
# default $L2F_SECURE, if set): only this process may publish the policy and run configuration.
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/common.sh"
run_dir="" config="$L2F_ROOT/deploy/configs/paper.textproto" args=()
while [[ $# -gt 0 ]]; do
  case "$1" in
    --run-dir) run_dir="$2"; shift 2 ;;
    --config) config="$2"; shift 2 ;;
    --steps|--seed|--domain-id) args+=("$1" "$2"); shift 2 ;;
    --resume) args+=(--resume); shift ;;
    --secure) L2F_SECURE="$(l2f_secure_dir "$2" learner)"; export L2F_SECURE; shift 2 ;;
    -h|--help) l2f_help; exit 0 ;;
    --version) l2f_version; exit 0 ;;
    *) l2f_usage_error "unknown argument '$1'" ;;
  esac
done
[[ -n "$run_dir" ]] || l2f_usage_error "--run-dir is required"
l2f_start learner "$run_dir" l2f_as_role learner "$L2F_BIN/l2f-learner" --config "$config" --run-dir "$run_dir" "${args[@]}"
