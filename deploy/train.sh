#!/usr/bin/env bash
# The main job: installs and builds (deploy/setup.sh), then trains with the learner, actors and
# evaluator as separate processes over DDS on loopback, shows progress, and leaves
# runs/<run-id>/ with config.textproto, logs/, metrics.jsonl, policy.pb (the last policy),
# best_policy.pb (the best on the evaluator's validation starts), checkpoint.pb, eval.json (the
# delivered policy on the FACTS section 9 test starts) and eval-final-policy.json (the last
# policy on them); see evaluator/include/l2f/evaluator/selection.hpp. Ctrl-C stops every
# process cleanly and leaves a resumable checkpoint.
#   deploy/train.sh [--actors A] [--envs N] [--steps S] [--config F] [--seed S]
#                   [--every-steps K] [--no-evaluator] [--final-policy-only] [--run-dir D]
# --every-steps: the live (validation) evaluation cadence in training steps, default 20000;
# --final-policy-only: deliver policy.pb whatever the validation says.
#   deploy/train.sh --resume runs/<run-id> [--steps S]
# Environment: L2F_DOMAIN_ID (DDS domain, default one per run), L2F_BIN (binaries, default
# build/bin), L2F_SKIP_SETUP=1 (no install/build step), CYCLONEDDS_URI (default loopback.xml).
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/common.sh"
actors=1 envs=1 steps="" seed=0 config="$L2F_ROOT/deploy/configs/paper.textproto" resume="" every=20000
evaluator=1 run_dir="" finish_args=()
while [[ $# -gt 0 ]]; do
  case "$1" in
    --actors) actors="$2"; shift 2 ;;
    --envs) envs="$2"; shift 2 ;;
    --steps) steps="$2"; shift 2 ;;
    --config) config="$2"; shift 2 ;;
    --seed) seed="$2"; shift 2 ;;
    --resume) resume="$2"; shift 2 ;;
    --every-steps) every="$2"; shift 2 ;;
    --no-evaluator) evaluator=0; shift ;;
    --final-policy-only) finish_args+=(--final-policy-only); shift ;;
    --run-dir) run_dir="$2"; shift 2 ;;
    -h|--help) sed -n '2,/^[^#]/{/^#/p}' "$0"; exit 0 ;;
    *) l2f_die "unknown argument '$1' (see --help)" ;;
  esac
done
for v in actors envs seed every; do
  [[ "${!v}" =~ ^[0-9]+$ ]] || l2f_die "--${v/every/every-steps} must be a non-negative integer, got '${!v}'"
done
[[ -z "$steps" || "$steps" =~ ^[0-9]+$ ]] || l2f_die "--steps must be a positive integer, got '$steps'"
(( actors >= 1 && envs >= 1 )) || l2f_die "--actors and --envs must be at least 1"

# L2F_SKIP_SETUP=1: use the build as it is (tests run this script from inside that build).
[[ -n "${L2F_SKIP_SETUP:-}" ]] || "$L2F_ROOT/deploy/setup.sh" >/dev/null

learner_args=()
if [[ -n "$resume" ]]; then
  run_dir="$(cd "$resume" && pwd)" || l2f_die "no run directory '$resume'"
  [[ -f "$run_dir/config.textproto" ]] || l2f_die "$run_dir has no config.textproto: not a run directory"
  config="$run_dir/config.textproto"
  learner_args+=(--resume)
else
  [[ -f "$config" ]] || l2f_die "no config file '$config'"
  if [[ -z "$run_dir" ]]; then
    run_dir="$L2F_ROOT/runs/$(date +%Y%m%d-%H%M%S)-seed$seed"
  fi
  mkdir -p "$run_dir"
  cp "$config" "$run_dir/config.textproto"
  config="$run_dir/config.textproto"
fi
[[ -n "$steps" ]] && learner_args+=(--steps "$steps")
# A domain of its own per run, so two runs on one host never meet (ports 7400 + 250 d, d <= 232):
# 1-99, clear of the tests' fixed domains (100-159) and l2f-bench-dds's (180, 181).
domain="${L2F_DOMAIN_ID:-$(( ($$ % 99) + 1 ))}"
echo "run directory: $run_dir (DDS domain $domain, $CYCLONEDDS_URI)"

stopping=0 tail_pid=""
stop_all() {
  stopping=1
  echo "stopping (the learner writes a checkpoint) ..."
  "$L2F_ROOT/deploy/stop.sh" --run-dir "$run_dir" >/dev/null || true
  [[ -z "$tail_pid" ]] || kill "$tail_pid" 2>/dev/null || true
  echo "resume with: deploy/train.sh --resume $run_dir"
  exit 130
}
trap stop_all INT TERM

# Started here (not through start-learner.sh) so that this shell can wait for its exit status.
l2f_start learner "$run_dir" "$L2F_BIN/l2f-learner" --config "$config" --run-dir "$run_dir" --seed "$seed" \
  --domain-id "$domain" "${learner_args[@]}"
l2f_start monitor-json "$run_dir" sh -c "exec '$L2F_BIN/l2f-monitor' --json --domain-id $domain >> '$run_dir/metrics.jsonl'"
"$L2F_ROOT/deploy/start-actors.sh" --run-dir "$run_dir" --count "$actors" --envs "$envs" --seed "$seed" --domain-id "$domain"
if (( evaluator )); then
  "$L2F_ROOT/deploy/start-evaluator.sh" --run-dir "$run_dir" --every-steps "$every" --domain-id "$domain"
fi
l2f_start monitor "$run_dir" "$L2F_BIN/l2f-monitor" --domain-id "$domain" --plain
tail -n +1 -F "$run_dir/logs/monitor.log" 2>/dev/null &
tail_pid=$!

learner_pid="$(cat "$run_dir/pids/learner.pid")"
status=0
wait "$learner_pid" || status=$?
kill "$tail_pid" 2>/dev/null || true
rm -f "$run_dir/pids/learner.pid"
(( stopping )) && exit 130
if (( status != 0 )); then
  "$L2F_ROOT/deploy/stop.sh" --run-dir "$run_dir" >/dev/null || true
  echo "the learner failed (exit $status); see $run_dir/logs/learner.log" >&2
  tail -n 20 "$run_dir/logs/learner.log" >&2 || true
  exit "$status"
fi

# The final evaluation needs only the run directory (no DDS), so it runs while the other
# processes stop: it validates policy.pb, picks the delivered policy and tests it.
echo "final evaluation (FACTS section 9, 100 test episodes) ..."
# The live evaluator stops first (it finishes an evaluation in flight, ~0.1 s), so that the kept
# best policy cannot change after the final step has chosen and tested it.
l2f_stop_pid_files 10 "$run_dir"/pids/evaluator*.pid
"$L2F_ROOT/deploy/stop.sh" --run-dir "$run_dir" >/dev/null &
stop_pid=$!
eval_status=0
"$L2F_BIN/l2f-evaluator" --finish-run "$run_dir" "${finish_args[@]}" \
  >>"$run_dir/logs/final-evaluation.log" 2>&1 || eval_status=$?
wait "$stop_pid" || true
(( eval_status == 0 )) || { tail -n 20 "$run_dir/logs/final-evaluation.log" >&2; exit 1; }
python3 - "$run_dir/eval.json" <<'PY' 2>/dev/null || cat "$run_dir/eval.json"
import json, sys
r = json.load(open(sys.argv[1]))
keys = ["survival_rate", "mean_episode_steps", "position_rmse_m", "final_position_error_m"]
s = r["selection"]
print("last policy (version %s):" % s["final_policy"]["policy_version"],
      json.dumps({k: s["final_policy"].get(k) for k in keys}))
print("delivered %s (version %s at step %s):" % (s["policy_file"], r["policy"]["policy_version"],
      r["policy"]["training_step"]), json.dumps({k: r.get(k) for k in keys}))
PY
echo "done: $run_dir"
