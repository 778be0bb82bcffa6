#!/usr/bin/env bash
# Starts l2f-policy-follower in the background: the flight-stack side of the policy topic, which
# flies the simulated Crazyflie at 500 Hz with the newest policy that passes the follower's gates
# (checksum, architecture, layout, test vector, run, version). Its log is
# D/logs/follower-<id>.log (the policy version it flies, the position error); deploy/stop.sh
# --run-dir D stops it.
#   deploy/start-follower.sh --run-dir D [--id K] [--pin-run RUN] [--pin-version V]
#                            [--duration-s S] [--domain-id X] [--secure DIR]
# --pin-run RUN: fly only policies of that run (otherwise the first run it receives);
# --duration-s S: stop after S seconds of flight (default: until stopped).
# --secure DIR: DDS Security with the follower credentials of DIR, which may read the policy
# topic and publish status and metrics, nothing else (deploy/security/make-credentials.sh;
# default $L2F_SECURE, if set).
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/common.sh"
run_dir="" id=0 args=()
while [[ $# -gt 0 ]]; do
  case "$1" in
    --run-dir) run_dir="$2"; shift 2 ;;
    --id) id="$2"; shift 2 ;;
    --pin-run|--pin-version|--duration-s|--domain-id) args+=("$1" "$2"); shift 2 ;;
    --secure) L2F_SECURE="$(l2f_secure_dir "$2" follower)"; export L2F_SECURE; shift 2 ;;
    -h|--help) l2f_help; exit 0 ;;
    --version) l2f_version; exit 0 ;;
    *) l2f_usage_error "unknown argument '$1'" ;;
  esac
done
[[ -n "$run_dir" ]] || l2f_usage_error "--run-dir is required"
# The id names the log and pid files: no path separators.
[[ "$id" =~ ^[A-Za-z0-9_-]+$ ]] || l2f_usage_error "--id must be letters, digits, '_' or '-', got '$id'"
# Not niced: a flight stack's control loop is the one process here that must keep its rate.
l2f_start "follower-$id" "$run_dir" l2f_as_role follower "$L2F_BIN/l2f-policy-follower" --id "$id" "${args[@]}"
