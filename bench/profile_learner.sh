#!/usr/bin/env bash
# Where the single-process trainer's time goes (issue 16, "profile first"): records l2f-train on
# a config with perf (linux-perf; user space, call graphs), then prints a table and one JSON line
# of the share of CPU samples per category: GEMM kernel (Eigen's and l2f::nn::dense's), GEMM
# operand packing, the layers' element-wise work (bias and activation forward, activation
# derivative and bias gradient backward), Adam and Polyak, replay sampling and gather, replay
# insertion, the worker hand-off (the team's spin and yield), the simulator and actor, kernel
# page clearing, and the rest; and
# the inclusive shares of the update's phases (target computation, critic update, actor update,
# minibatch sampling). Also the wall time of the recorded run (perf's sampling adds a few %).
#   bench/profile_learner.sh [--config F] [--steps S] [--workers W] [--seed N] [--frequency HZ]
#                            [--out DIR]
# Defaults: deploy/configs/paper.textproto, 1,000,000 steps (the whole paper run: the replay
# buffer fills, so sampling costs what it costs at the end), 2 workers, seed 0, 999 Hz.
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/../deploy/common.sh"
config="$L2F_ROOT/deploy/configs/paper.textproto" steps=1000000 workers=2 seed=0 frequency=999
out="${TMPDIR:-/tmp}/l2f-profile-$$"
while [[ $# -gt 0 ]]; do
  case "$1" in
    --config) config="$2"; shift 2 ;;
    --steps) steps="$2"; shift 2 ;;
    --workers) workers="$2"; shift 2 ;;
    --seed) seed="$2"; shift 2 ;;
    --frequency) frequency="$2"; shift 2 ;;
    --out) out="$2"; shift 2 ;;
    -h|--help) l2f_help; exit 0 ;;
    --version) l2f_version; exit 0 ;;
    *) l2f_usage_error "unknown argument '$1'" ;;
  esac
done
for v in "$steps" "$workers" "$seed" "$frequency"; do
  [[ "$v" =~ ^[0-9]+$ ]] || l2f_usage_error "--steps, --workers, --seed and --frequency take non-negative integers, not '$v'"
done
[[ -r "$config" ]] || l2f_die "cannot read $config"
[[ -x "$L2F_BIN/l2f-train" ]] || l2f_die "no $L2F_BIN/l2f-train: run deploy/setup.sh first"
command -v perf >/dev/null || l2f_die "perf is missing (apt-get install linux-perf)"
rm -rf "$out"
mkdir -p "$out"
start=$(date +%s.%N)
perf record -g -F "$frequency" -o "$out/perf.data" -- "$L2F_BIN/l2f-train" --config "$config" --steps "$steps" \
  --workers "$workers" --seed "$seed" --out "$out/run" --checkpoint-interval 0 --no-replay-in-checkpoint \
  --log-level warn >"$out/train.json" 2>"$out/train.log" || l2f_die "perf record of l2f-train failed: see $out/train.log"
end=$(date +%s.%N)
perf report -i "$out/perf.data" --no-children --sort symbol -g none --percent-limit 0 --stdio >"$out/self.txt" 2>/dev/null
perf report -i "$out/perf.data" --children --sort symbol -g none --percent-limit 0 --stdio >"$out/children.txt" 2>/dev/null
python3 - "$out" "$start" "$end" "$steps" "$workers" "$config" <<'PY'
import json, re, sys
out, start, end, steps, workers, config = sys.argv[1], float(sys.argv[2]), float(sys.argv[3]), int(sys.argv[4]), int(sys.argv[5]), sys.argv[6]
# "  12.34%  [.] symbol   -  -" (perf pads the symbol and appends empty columns).
line = re.compile(r"^\s*([0-9.]+)%\s+(?:([0-9.]+)%\s+)?\[[.k]\]\s+(.*?)(?:\s+-\s+-)?\s*$")
def read(path):
    rows = []
    for text in open(path):
        m = line.match(text)
        if m: rows.append((float(m.group(1)), m.group(2), m.group(3)))
    return rows
# First matching category wins; the patterns are symbol names of this build.
categories = [
    ("gemm_kernel", r"gebp_kernel|general_matrix_vector_product|nn::dense::"),
    ("gemm_packing", r"gemm_pack_"),
    ("layer_elementwise_forward", r"l2f::nn::Mlp<float>::forward"),
    ("layer_elementwise_backward", r"l2f::nn::Mlp<float>::backward"),
    ("adam_polyak", r"Adam<float>::(step|update)|polyak_update"),
    ("replay_sample_gather", r"ReplayBuffer::(write_columns|sample|gather|previous_slot)"),
    ("replay_insert", r"ReplayBuffer::(add|history_complete|insert_sampleable|ReplayBuffer)|ReplayAdder"),
    ("worker_handoff", r"WorkerTeam|sched_yield|finish_task_switch|__schedule|futex|syscall"),
    ("simulator_actor", r"l2f::actor::|l2f::sim|Quadrotor|quadrotor|observe|sincos|expf|logf|Rng::|fill_normal"),
    ("kernel_page_clearing", r"clear_page|memset"),
]
shares = {name: 0.0 for name, _ in categories}
shares["other"] = 0.0
top_other = []
for percent, _, symbol in read(f"{out}/self.txt"):
    for name, pattern in categories:
        if re.search(pattern, symbol):
            shares[name] += percent
            break
    else:
        shares["other"] += percent
        top_other.append((percent, symbol[:90]))
# Each phase sums the inclusive shares of the symbols it matches (the worker team's tasks: the
# critic update's are its shares' targets and its critics' passes, which do not nest).
phases = {"compute_targets": r"Td3::compute_targets$",
          "critic_update": r"Td3::critic_step_(by_critic|data_parallel)\(.*\)::\{lambda\(int\)#[12]\}::operator\(\)",
          "actor_update": r"Td3::actor_step\(.*\)::\{lambda\(int\)#1\}::operator\(\)", "minibatch_sampling": r"ReplayBuffer::sample$",
          "optimizer_steps": r"Adam<float>::update"}
inclusive = {}
for percent, _, symbol in read(f"{out}/children.txt"):
    for name, pattern in phases.items():
        if re.search(pattern, symbol):
            inclusive[name] = inclusive.get(name, 0.0) + percent
result = {"config": config, "steps": steps, "workers": workers, "wall_s": round(end - start, 1),
          "self_share_percent": {k: round(v, 2) for k, v in shares.items()},
          "inclusive_share_percent": {k: round(inclusive.get(k, 0.0), 2) for k in phases},
          "largest_other": [f"{p:.2f}% {s}" for p, s in sorted(top_other, reverse=True)[:5]]}
print(f"# l2f-train {steps} steps, {workers} worker(s): {result['wall_s']} s wall under perf")
print("| category (self time) | share of samples [%] |\n|---|---|")
for k, v in sorted(shares.items(), key=lambda kv: -kv[1]):
    print(f"| {k} | {v:.1f} |")
print("| phase (inclusive; the critic update includes its target computation) | share [%] |\n|---|---|")
for k in phases:
    print(f"| {k} | {inclusive.get(k, 0.0):.1f} |")
print(json.dumps(result))
PY
