#!/usr/bin/env bash
# The main job: installs and builds (deploy/setup.sh), then trains with the learner, actors and
# evaluator as separate processes over DDS on loopback, shows progress, and leaves
# runs/<run-id>/ with config.textproto, logs/ (setup's build log is build/setup.log),
# curve.jsonl and curve.csv (the learning curve, the schema of l2f-train's), metrics.jsonl and
# status.jsonl (what the metrics and status topics carried), policy.pb (the last policy),
# best_policy.pb (the best on the evaluator's validation starts), checkpoint.pb, eval.json (the
# delivered policy on the FACTS section 9 test starts), eval-final-policy.json (the last
# policy on them; see evaluator/include/l2f/evaluator/selection.hpp) and final-policy.ready (the
# learner's word that policy.pb is final: the final evaluation starts on it). Ctrl-C stops every
# process cleanly and leaves a resumable checkpoint. It shows one line per phase from the first
# second, then a progress line (steps, steps/s, elapsed, ETA, policy version, last validation
# survival; rewritten in place on a terminal); the monitor's table is in runs/<run-id>/monitor.txt.
# The default config is deploy/configs/robust-grace-4m.textproto (it flies the paper's airframe
# and the heavier one of FACTS section 10; its header has its figures; precise-2m.textproto is
# more precise on the paper's airframe alone; deploy/configs/paper.textproto reproduces the paper).
#   deploy/train.sh [--actors A] [--envs N] [--steps S] [--config F] [--seed S]
#                   [--every-steps K] [--no-evaluator] [--final-policy-only] [--run-dir D] [--table]
#                   [--secure DIR]
# --every-steps: the live (validation) evaluation cadence in training steps, default 20000;
# --final-policy-only: deliver policy.pb whatever the validation says; --table: show the
# monitor's table instead of the progress line; --secure DIR: DDS Security with the credentials of
# deploy/security/make-credentials.sh --out DIR (each process with its role's).
#   deploy/train.sh --resume runs/<run-id> [--steps S]
# Environment: L2F_DOMAIN_ID (DDS domain, default one per run), L2F_BIN (binaries, default
# build/bin), L2F_SKIP_SETUP=1 (no install/build step), CYCLONEDDS_URI (default loopback.xml).
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/common.sh"
actors=1 envs=1 steps="" seed=0 config="$L2F_ROOT/deploy/configs/robust-grace-4m.textproto" resume="" every=20000
evaluator=1 run_dir="" finish_args=() show_table=0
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
    --secure) L2F_SECURE="$(l2f_secure_dir "$2" learner actor evaluator monitor)"; export L2F_SECURE; shift 2 ;;
    --table) show_table=1; shift ;;
    -h|--help) l2f_help; exit 0 ;;
    --version) l2f_version; exit 0 ;;
    *) l2f_usage_error "unknown argument '$1'" ;;
  esac
done
for v in actors envs seed every; do
  [[ "${!v}" =~ ^[0-9]+$ ]] || l2f_usage_error "--${v/every/every-steps} must be a non-negative integer, got '${!v}'"
done
[[ -z "$steps" || "$steps" =~ ^[0-9]+$ ]] || l2f_usage_error "--steps must be a positive integer, got '$steps'"
(( actors >= 1 && envs >= 1 )) || l2f_usage_error "--actors and --envs must be at least 1"

# L2F_SKIP_SETUP=1: use the build as it is (tests run this script from inside that build).
# Setup prints a line per phase (packages, configure, build with its count) and logs the rest.
if [[ -z "${L2F_SKIP_SETUP:-}" ]]; then
  "$L2F_ROOT/deploy/setup.sh"
fi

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
echo "train: run directory $run_dir (DDS domain $domain, $CYCLONEDDS_URI)"

stopping=0
watcher=""
stop_all() {
  stopping=1
  [[ -n "$watcher" ]] && kill "$watcher" 2>/dev/null
  echo
  echo "train: stopping (the learner writes a checkpoint) ..."
  "$L2F_ROOT/deploy/stop.sh" --run-dir "$run_dir" >/dev/null || true
  echo "train: resume with: deploy/train.sh --resume $run_dir"
  exit 130
}
trap stop_all INT TERM

echo "train: starting the learner, $actors actor(s) x $envs env(s)$( (( evaluator )) && echo ", the live evaluator") and the monitor"
# The learner writes this once policy.pb is final, before its checkpoint.pb (learner/include/l2f/
# learner/service.hpp, kFinalPolicyMarker); one left by an earlier segment of the run must not count.
marker="$run_dir/final-policy.ready"
rm -f "$marker"
# Started here (not through start-learner.sh) so that this shell can wait for its exit status.
l2f_start learner "$run_dir" l2f_as_role learner "$L2F_BIN/l2f-learner" --config "$config" --run-dir "$run_dir" --seed "$seed" \
  --domain-id "$domain" "${learner_args[@]}"
# The live evaluator before the actors: it joins DDS and takes the run configuration while the
# learner still waits for actors, so it follows the run from the first policy on (started after
# them, at nice 10, a loaded machine could keep it from joining a short run at all).
if (( evaluator )); then
  "$L2F_ROOT/deploy/start-evaluator.sh" --run-dir "$run_dir" --every-steps "$every" --domain-id "$domain"
fi
# Actors at nice 10: on one machine the learner is the bottleneck (bench/scaling.sh: actors are
# blocked at its ratio limiter nearly all the time), so their spare CPU goes to its update threads
# (bench/service_bar.sh, back to back: 1.14x l2f-train's wall time with the actor at nice 0, 1.04x niced).
"$L2F_ROOT/deploy/start-actors.sh" --run-dir "$run_dir" --count "$actors" --envs "$envs" --seed "$seed" --domain-id "$domain" \
  --nice 10
# The monitor records both topics into the run directory and shows the progress line (or the
# table) on this script's output; its own log lines go to logs/monitor.log.
monitor_view=(--progress)
(( show_table )) && monitor_view=(--plain)
echo "train: the monitor's table: $run_dir/monitor.txt (or build/bin/l2f-monitor --domain-id $domain)"
l2f_as_role monitor "$L2F_BIN/l2f-monitor" --domain-id "$domain" --record-dir "$run_dir" --table-file "$run_dir/monitor.txt" \
  "${monitor_view[@]}" 2>>"$run_dir/logs/monitor.log" &
echo $! >"$run_dir/pids/monitor.pid"

learner_pid="$(cat "$run_dir/pids/learner.pid")"
# The final evaluation needs only the run directory (no DDS). The live evaluator stops first (it
# finishes an evaluation in flight, ~0.1 s), so that the kept best policy cannot change after the
# final step has chosen and tested it; finish-run then validates policy.pb, picks the delivered
# policy and tests it, its summary on its standard output.
evaluated=0 eval_status=0 summary=""
stop_live_evaluator() { l2f_stop_pid_files 10 "$run_dir"/pids/evaluator*.pid; }
finish_run() {
  evaluated=1
  summary="$("$L2F_BIN/l2f-evaluator" finish-run "$run_dir" "${finish_args[@]}" 2>>"$run_dir/logs/final-evaluation.log")" ||
    eval_status=$?
}
# Whichever comes first: the learner's exit, or its final policy on disk (the marker). The second
# lets the final evaluation run while the learner writes its 235 MB checkpoint.pb (about 0.5 s of a
# 25 s paper run on two cores). The watcher sleeps through the shell's own read timeout on a pipe
# that never has data: no process per poll.
( exec 9<> <(:); until [[ -e "$marker" ]]; do read -r -t 0.05 -u 9 || true; done ) &
watcher=$!
status=0 first=""
wait -n -p first "$learner_pid" "$watcher" || status=$?
if [[ "$first" == "$watcher" ]]; then
  watcher=""
  status=0
  stop_live_evaluator
  finish_run
  wait "$learner_pid" || status=$?
else
  kill "$watcher" 2>/dev/null || true
  wait "$watcher" 2>/dev/null || true
  watcher=""
fi
rm -f "$run_dir/pids/learner.pid"
(( stopping )) && exit 130
# The monitor ends its progress line before anything else is printed.
l2f_stop_pid_files 5 "$run_dir/pids/monitor.pid"
if (( status != 0 )); then
  "$L2F_ROOT/deploy/stop.sh" --run-dir "$run_dir" >/dev/null || true
  echo "train: the learner failed (exit $status); see $run_dir/logs/learner.log" >&2
  tail -n 20 "$run_dir/logs/learner.log" >&2 || true
  exit "$status"
fi

echo "train: final evaluation (FACTS section 9, 100 test episodes), log $run_dir/logs/final-evaluation.log"
# Unless it ran already: the live evaluator stops, then the final evaluation runs while stop.sh
# stops the rest (actors, followers).
(( evaluated )) || stop_live_evaluator
"$L2F_ROOT/deploy/stop.sh" --run-dir "$run_dir" >/dev/null &
stop_pid=$!
(( evaluated )) || finish_run
wait "$stop_pid" || true
(( eval_status == 0 )) || { tail -n 20 "$run_dir/logs/final-evaluation.log" >&2; exit 1; }
[[ -n "$summary" ]] && printf '%s\n' "$summary"
echo "train: done, $run_dir"
