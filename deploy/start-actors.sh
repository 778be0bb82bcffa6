#!/usr/bin/env bash
# Starts actor processes in the background; they take the environment from the learner.
#   deploy/start-actors.sh --run-dir D [--count A] [--envs N] [--seed S] [--first-id K] [--domain-id X] [--nice N]
#                         [--secure DIR]
# On another host: point CYCLONEDDS_URI at deploy/cyclonedds/multihost.xml with the learner's
# host as a peer, and give each host its own --first-id. --secure DIR: DDS Security with the
# actor credentials of DIR (deploy/security/make-credentials.sh; default $L2F_SECURE, if set).
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/common.sh"
run_dir="" count=1 envs=1 seed=0 first_id=0 niceness=0 args=()
while [[ $# -gt 0 ]]; do
  case "$1" in
    --run-dir) run_dir="$2"; shift 2 ;;
    --count) count="$2"; shift 2 ;;
    --envs) envs="$2"; shift 2 ;;
    --seed) seed="$2"; shift 2 ;;
    --first-id) first_id="$2"; shift 2 ;;
    --nice) niceness="$2"; shift 2 ;;
    --domain-id) args+=("$1" "$2"); shift 2 ;;
    --secure) L2F_SECURE="$(l2f_secure_dir "$2" actor)"; export L2F_SECURE; shift 2 ;;
    -h|--help) l2f_help; exit 0 ;;
    --version) l2f_version; exit 0 ;;
    *) l2f_usage_error "unknown argument '$1'" ;;
  esac
done
[[ -n "$run_dir" ]] || l2f_usage_error "--run-dir is required"
[[ "$count" =~ ^[0-9]+$ && "$count" -ge 1 ]] || l2f_usage_error "--count must be a positive integer, got '$count'"
for ((k = 0; k < count; ++k)); do
  id=$((first_id + k))
  l2f_start "actor-$id" "$run_dir" l2f_as_role actor nice -n "$niceness" "$L2F_BIN/l2f-actor" --actor-id "$id" --envs "$envs" \
    --seed "$((seed * 1000 + id))" "${args[@]}"
done
