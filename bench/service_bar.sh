#!/usr/bin/env bash
# The main job's speed bar, measured: the single-process trainer (build/bin/l2f-train) and then
# deploy/train.sh with the same config, seed and steps, one after the other on this machine, and
# one JSON line per pair with both wall times, their ratio (bar: at most 1.10 with 1 actor x 1
# env) and the test survival of the service's last and delivered policies (bar: delivered
# survival_rate >= 0.95, seed 0). Needs a build (deploy/setup.sh); a pair of 1M-step paper runs
# takes 2.5 to 4 minutes on two cores. Pairs alternate, so a machine whose speed drifts affects
# both sides of a pair alike: compare within a pair, and over several.
# --same-selection: l2f-train also validates a version every 20,000 steps and keeps the best
# (--keep-best-every 20000, the cadence of train.sh's live evaluator), so that both runs do the
# same work and deliver the same way; without it l2f-train validates nothing.
# Both sides' CPU seconds (user + system) come from the "resources:" line each process logs as it
# stops: l2f-train's, and the service's per log file (learner, actor, evaluators, monitor) and
# summed. On two cores a service whose processes together need more CPU than l2f-train cannot
# match its wall time; the per-process figures say which one takes the rest.
# Each run's checkpoints (about 1 GB per pair of 1M-step runs) are deleted once the pair's line
# is printed; --keep-checkpoints keeps them. Logs, policies and evaluations stay in DIR.
#   bench/service_bar.sh [--pairs P] [--actors A] [--envs N] [--steps S] [--config F] [--seed S]
#                        [--same-selection] [--keep-checkpoints] [--out DIR]
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/../deploy/common.sh"
root="$L2F_ROOT"
pairs=1 actors=1 envs=1 steps=1000000 seed=0 config="$root/deploy/configs/paper.textproto"
keep_best=() keep_checkpoints=0
out="${TMPDIR:-/tmp}/l2f-service-bar-$$"
while [[ $# -gt 0 ]]; do
  case "$1" in
    --pairs) pairs="$2"; shift 2 ;;
    --actors) actors="$2"; shift 2 ;;
    --envs) envs="$2"; shift 2 ;;
    --steps) steps="$2"; shift 2 ;;
    --config) config="$2"; shift 2 ;;
    --seed) seed="$2"; shift 2 ;;
    --out) out="$2"; shift 2 ;;
    --same-selection) keep_best=(--keep-best-every 20000); shift ;;
    --keep-checkpoints) keep_checkpoints=1; shift ;;
    -h|--help) l2f_help; exit 0 ;;
    --version) l2f_version; exit 0 ;;
    *) l2f_usage_error "unknown argument '$1'" ;;
  esac
done
bin="${L2F_BIN:-$root/build/bin}"
[[ -x "$bin/l2f-train" ]] || { echo "service_bar.sh: no $bin/l2f-train: run deploy/setup.sh first" >&2; exit 1; }
mkdir -p "$out"
now() { date +%s.%N; }
for (( i = 0; i < pairs; ++i )); do
  rm -rf "$out/train-$i" "$out/service-$i"
  t0=$(now)
  "$bin/l2f-train" --config "$config" --seed "$seed" --steps "$steps" --out "$out/train-$i" "${keep_best[@]}" \
    > "$out/train-$i.json" 2> "$out/train-$i.log"
  t1=$(now)
  # The whole main job after the build: its setup step finds nothing to do.
  "$root/deploy/train.sh" --steps "$steps" --config "$config" --seed "$seed" --actors "$actors" \
    --envs "$envs" --run-dir "$out/service-$i" > "$out/service-$i.log" 2>&1
  t2=$(now)
  python3 - "$t0" "$t1" "$t2" "$out/train-$i.json" "$out/service-$i/eval.json" "$actors" "$envs" \
    "${#keep_best[@]}" "$out/train-$i.log" "$out/service-$i/logs" <<'PY'
import glob, json, os, re, sys
t0, t1, t2 = map(float, sys.argv[1:4])
# Each process logs "resources: U s user CPU, S s system CPU, M MB max resident" as it stops
# (common/include/l2f/log.hpp); CPU seconds are user + system, per log file.
line = re.compile(r"resources: ([0-9.]+) s user CPU, ([0-9.]+) s system CPU, ([0-9.]+) MB max resident")
def cpu_s(path):
    found = [m for m in map(line.search, open(path, errors="replace")) if m]
    return round(float(found[-1][1]) + float(found[-1][2]), 2) if found else None
service_cpu = {os.path.basename(p)[:-4]: cpu_s(p) for p in sorted(glob.glob(os.path.join(sys.argv[10], "*.log")))}
service_cpu = {k: v for k, v in service_cpu.items() if v is not None}
updates = [m for m in map(re.compile(r"time: ([0-9.]+) s updates").search,
                          open(os.path.join(sys.argv[10], "learner.log"), errors="replace")) if m]
trainer = json.loads(open(sys.argv[4]).read().strip().splitlines()[-1])
service = json.load(open(sys.argv[5]))
last = service["selection"]["final_policy"]
print(json.dumps({
    "actors": int(sys.argv[6]), "envs": int(sys.argv[7]), "l2f_train_keeps_best": sys.argv[8] != "0",
    "l2f_train_wall_s": round(t1 - t0, 2), "train_sh_wall_s": round(t2 - t1, 2),
    "wall_ratio": round((t2 - t1) / (t1 - t0), 3),
    "l2f_train_survival_rate": trainer.get("survival_rate"),
    "l2f_train_delivered_survival_rate": trainer.get("delivered", {}).get("survival_rate"),
    "train_sh_last_policy_survival_rate": last.get("survival_rate"),
    "train_sh_delivered_survival_rate": service.get("survival_rate"),
    "train_sh_delivered_final_position_error_m": service.get("final_position_error_m"),
    "train_sh_delivered_policy_version": service["policy"]["policy_version"],
    "l2f_train_cpu_s": cpu_s(sys.argv[9]),
    "train_sh_cpu_s": round(sum(service_cpu.values()), 2),
    "train_sh_cpu_s_by_log": service_cpu,
    "train_sh_learner_updates_s": float(updates[-1][1]) if updates else None,
}))
PY
  if (( ! keep_checkpoints )); then
    rm -rf "$out/train-$i/checkpoint.pb" "$out/train-$i/checkpoints" \
      "$out/service-$i/checkpoint.pb" "$out/service-$i/checkpoints"
  fi
done
