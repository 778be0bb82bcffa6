#!/usr/bin/env bash
# How the service scales with actors (issue 16): runs bench/load.sh (deploy/train.sh without the
# evaluator, loopback DDS) once per actor count with the same envs per actor and steps, and
# prints a markdown table and one JSON line per run: wall time of the run, the learner's critic
# updates per second, the shares of the learner's wall time spent updating and waiting for data,
# and how long actors waited at the learner's ratio limiter (mean share of the run each actor's
# writes were blocked). Reading it: a learner that waits for data is starved (more actor cores,
# i.e. another host, would speed the run up); actors that are blocked are held back by the
# learner (another actor host buys nothing; only learner cores do). On one 2-core machine the
# actors and the learner share the cores, so many actors also slow the learner down.
#   bench/scaling.sh [--actors "1 2 4 8"] [--envs N] [--steps S] [--config F] [--out DIR]
# Defaults: 1, 2, 4 and 8 actors x 8 envs, 1,000,000 steps, deploy/configs/paper.textproto.
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/../deploy/common.sh"
actors_list="1 2 4 8" envs=8 steps=1000000 config="$L2F_ROOT/deploy/configs/paper.textproto"
out="${TMPDIR:-/tmp}/l2f-scaling-$$"
while [[ $# -gt 0 ]]; do
  case "$1" in
    --actors) actors_list="$2"; shift 2 ;;
    --envs) envs="$2"; shift 2 ;;
    --steps) steps="$2"; shift 2 ;;
    --config) config="$2"; shift 2 ;;
    --out) out="$2"; shift 2 ;;
    -h|--help) l2f_help; exit 0 ;;
    --version) l2f_version; exit 0 ;;
    *) l2f_usage_error "unknown argument '$1'" ;;
  esac
done
for v in $actors_list "$envs" "$steps"; do
  [[ "$v" =~ ^[1-9][0-9]*$ ]] || l2f_usage_error "--actors, --envs and --steps take positive integers, not '$v'"
done
[[ -r "$config" ]] || l2f_die "cannot read $config"
mkdir -p "$out"
: >"$out/runs.jsonl"
for a in $actors_list; do
  echo "[$a actor(s) x $envs envs, $steps steps]" >&2
  "$L2F_ROOT/bench/load.sh" --actors "$a" --envs "$envs" --steps "$steps" --config "$config" --out "$out/a$a" |
    tail -n 1 >>"$out/runs.jsonl"
done
python3 - "$out/runs.jsonl" "$steps" "$config" <<'PY'
import json, sys
runs = [json.loads(l) for l in open(sys.argv[1]) if l.strip()]
pct = lambda v: "-" if v is None else f"{100 * v:.0f}"
num = lambda v, f="{:.0f}": "-" if v is None else f.format(v)
print(f"# Service scaling: {sys.argv[2]} steps, {sys.argv[3]}")
print("| actors x envs | wall [s] | learner critic updates/s | learner updating [%] | learner waiting for data [%] | actors blocked at the limiter [%] |")
print("|---|---|---|---|---|---|")
for r in runs:
    print(f"| {r['actors']} x {r['envs']} | {num(r['wall_s'], '{:.1f}')} | {num(r.get('learner_critic_updates_per_s'))} "
          f"| {pct(r.get('learner_updating_share'))} | {pct(r.get('learner_waiting_for_data_share'))} | {pct(r.get('actor_blocked_share_mean'))} |")
for r in runs:
    print(json.dumps(r))
PY
