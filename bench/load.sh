#!/usr/bin/env bash
# Load of many actors on one learner (ROADMAP "Load"): runs deploy/train.sh with A actors x N
# envs, samples every process's resident memory once a second from /proc, and prints one JSON
# line: steps, wall time, what the learner counted (sequence gaps, rejected steps), and memory:
# the learner's resident MB at 25/50/75/100 % of the run (the replay buffer is resident from its
# allocation on, so growth between them is anything else growing), and each actor's growth from
# its first to its last sample; and the update ratio: critic updates per step at the end and the
# largest update backlog (steps ahead of the ratio) the learner reported, which its limiter keeps
# within service.max_ratio_error_steps; and after the replay buffer filled (the first learner
# sample with steps_ingested >= td3.replay_capacity of the config): when, the learner's resident
# MB then, at the end and at most since, i.e. whether anything still grows once replay is
# full; and where the time went: the learner's critic updates per second of its wall time, the
# shares of its wall time spent updating, ingesting and waiting for data, and the mean share of
# it each actor spent blocked on the learner (back-pressure of the ratio limiter). Loopback DDS
# like every script; bench/scaling.sh tabulates it over actor counts.
#   bench/load.sh [--actors A] [--envs N] [--steps S] [--seconds T] [--config F] [--out DIR]
# --seconds T: stop the run after T seconds (deploy/train.sh's SIGTERM path: every process stops,
# the learner checkpoints; no final evaluation) instead of at the step target.
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/../deploy/common.sh"
root="$L2F_ROOT"
actors=8 envs=8 steps=1000000 seconds="" config="$root/deploy/configs/paper.textproto"
out="${TMPDIR:-/tmp}/l2f-load-$$"
while [[ $# -gt 0 ]]; do
  case "$1" in
    --actors) actors="$2"; shift 2 ;;
    --envs) envs="$2"; shift 2 ;;
    --steps) steps="$2"; shift 2 ;;
    --seconds) seconds="$2"; shift 2 ;;
    --config) config="$2"; shift 2 ;;
    --out) out="$2"; shift 2 ;;
    -h|--help) l2f_help; exit 0 ;;
    --version) l2f_version; exit 0 ;;
    *) l2f_usage_error "unknown argument '$1'" ;;
  esac
done
rm -rf "$out"
mkdir -p "$out"
samples="$out/memory.tsv"
start=$(date +%s.%N)
"$root/deploy/train.sh" --steps "$steps" --config "$config" --actors "$actors" --envs "$envs" \
  --no-evaluator --run-dir "$out/run" > "$out/train.log" 2>&1 &
train_pid=$!
stop_requested=0
# time_s role pid resident_kB, for every process with a pid file of the run.
while kill -0 "$train_pid" 2>/dev/null; do
  now=$(date +%s.%N)
  for f in "$out"/run/pids/learner.pid "$out"/run/pids/actor-*.pid; do
    [[ -f "$f" ]] || continue
    pid=$(cat "$f" 2>/dev/null) || continue
    rss=$(awk '/^VmRSS:/ {print $2}' "/proc/$pid/status" 2>/dev/null) || continue
    [[ -n "$rss" ]] && printf '%s\t%s\t%s\t%s\n' "$now" "$(basename "$f" .pid)" "$pid" "$rss" >> "$samples"
  done
  if [[ -n "$seconds" ]] && (( stop_requested == 0 )) &&
     awk -v a="$now" -v b="$start" -v t="$seconds" 'BEGIN { exit !(a - b >= t) }'; then
    kill -TERM "$train_pid" 2>/dev/null || true
    stop_requested=1
  fi
  sleep 1
done
status=0
wait "$train_pid" || status=$?
end=$(date +%s.%N)
# Stopped on request: train.sh reports the interruption with 130.
(( stop_requested && status == 130 )) && status=0
if (( status != 0 )); then
  echo "load.sh: deploy/train.sh failed (exit $status); see $out/train.log" >&2
  tail -n 20 "$out/train.log" >&2
  exit 1
fi
python3 - "$samples" "$out/run/metrics.jsonl" "$start" "$end" "$actors" "$envs" "$config" <<'PY'
import json, re, sys
samples_path, metrics_path, start, end, actors, envs, config = sys.argv[1:]
capacity = re.search(r"replay_capacity:\s*(\d+)", open(config).read())
capacity = int(capacity.group(1)) if capacity else 1000000  # the schema default (config.proto)
full_at = None
samples = {}
for line in open(samples_path):
    t, role, pid, kb = line.split("\t")
    samples.setdefault(role, []).append((float(t), int(kb) / 1024))
last = {}
backlog_max = None
actor_blocked = {}  # actor id -> (cumulative seconds its adder waited for the learner, its running time)
for line in open(metrics_path):
    try:
        j = json.loads(line)
    except ValueError:
        continue
    if j.get("role") == "actor" and isinstance(j.get("values", {}).get("blocked_s"), (int, float)):
        # Against the actor's own running time when it reports one (it starts before the learner).
        running = j["values"].get("running_s")
        actor_blocked[j.get("id")] = (j["values"]["blocked_s"], running if isinstance(running, (int, float)) and running > 0 else None)
    if j.get("role") == "learner" and "values" in j:
        last = j["values"]
        if full_at is None and (last.get("steps_ingested") or 0) >= capacity:
            full_at = j.get("time_s")
        if isinstance(last.get("update_backlog"), (int, float)):
            backlog_max = max(backlog_max or 0, last["update_backlog"])
learner = samples.get("learner", [])
fractions = {str(int(f * 100)): round(learner[min(len(learner) - 1, int(f * (len(learner) - 1)))][1], 1)
             for f in (0.25, 0.5, 0.75, 1.0)} if learner else {}
after_fill = None
if full_at is not None and learner:
    tail = [mb for t, mb in learner if t >= full_at]
    if tail:
        after_fill = {"buffer_full_at_s": round(full_at - float(start), 1), "at_fill_mb": round(tail[0], 1),
                      "end_mb": round(tail[-1], 1), "max_mb": round(max(tail), 1),
                      "growth_mb": round(tail[-1] - tail[0], 1)}
actor_growth = {r: round(v[-1][1] - v[0][1], 1) for r, v in sorted(samples.items()) if r.startswith("actor")}
# Where the learner's time went (its own clocks) and how long actors waited for it: a learner
# that waits for data is starved by its actors, actors that wait are held by its ratio limiter.
learner_wall = last.get("wall_s") or 0
share = lambda seconds: round(seconds / learner_wall, 3) if learner_wall and isinstance(seconds, (int, float)) else None
print(json.dumps({
    "actors": int(actors), "envs": int(envs), "wall_s": round(float(end) - float(start), 2),
    "steps_ingested": last.get("steps_ingested"), "sequence_gaps": last.get("sequence_gaps"),
    "rejected_steps": last.get("rejected_steps"),
    "critic_updates_per_step": last.get("critic_updates_per_step"), "update_backlog_max": backlog_max,
    "learner_wall_s": round(learner_wall, 2) if learner_wall else None,
    "learner_critic_updates_per_s": round(last["critic_updates"] / learner_wall, 1) if learner_wall and last.get("critic_updates") else None,
    "learner_updating_share": share(last.get("time_updates_s")), "learner_waiting_for_data_share": share(last.get("time_waiting_s")),
    "learner_ingest_share": share(last.get("time_ingest_s")),
    "actor_blocked_share_mean": round(sum((b / running if running else share(b) or 0) for b, running in actor_blocked.values()) / len(actor_blocked), 3) if actor_blocked and learner_wall else None,
    "learner_resident_mb": fractions,
    "learner_resident_max_mb": round(max(mb for _, mb in learner), 1) if learner else None,
    "replay_capacity": capacity, "learner_after_buffer_full": after_fill,
    "actor_resident_growth_mb": actor_growth,
    "actor_resident_max_mb": round(max((mb for r, v in samples.items() if r.startswith("actor") for _, mb in v), default=0), 1),
}))
PY
