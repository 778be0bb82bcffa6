#!/usr/bin/env bash
# The every-seed study (issue 11): trains seeds 0 .. N-1 of a config with l2f-train for each
# update-worker count, flies every last policy by the evaluation protocol (FACTS.md section 9,
# 100 test starts, seed 0) on the paper's airframe and on the heavier one of FACTS section 10,
# and writes OUT/{table.md,results.json,seed_study.svg}: survival rate and final position error
# per run, the runs at survival >= 0.95 and the median final error per worker count and airframe;
# "paper-reference-rules" flies the paper airframe without observation noise and disturbances, as
# the reference's own evaluation did (l2f-evaluator hover --reference-rules), for comparing with it.
# What training did in each run (deploy/experiments/training_curves.py: episode length, critic
# loss, start-state Q, actor saturation, validation survival over training, and when a failing
# run's policy went wrong) goes to OUT/{training.md,training.json,training.svg}.
# Policies already trained (OUT/runs/w<W>/steps<N>/seed<S>/policy.pb) are reused.
set -euo pipefail
# shellcheck source=deploy/experiments/lib.sh
source "$(dirname "${BASH_SOURCE[0]}")/lib.sh"

config="$L2F_ROOT/deploy/configs/paper.textproto" seeds=10 steps="" workers="1 2" jobs=1 episodes=100 validate_every=20000
airframes="paper=$L2F_ROOT/deploy/airframes/crazyflie-2024.textproto heavy=$L2F_ROOT/deploy/airframes/crazyflie-heavy.textproto"
out=""
usage() {
  cat <<USAGE
usage: deploy/experiments/seed_study.sh [--config FILE] [--seeds N] [--steps N] [--workers "1 2"] [--jobs N]
                                        [--episodes N] [--validate-every N] [--out DIR]
  --config FILE    run config to train (default deploy/configs/paper.textproto)
  --seeds N        seeds 0 .. N-1 per worker count (default $seeds)
  --steps N        training steps per run (default: the config's total_steps, 1,000,000 if it has none)
  --workers LIST   update-worker counts (l2f-train --workers), one study each (default "$workers";
                   runs with 1 and 2 workers train the same policies since td3.update_shares, so the
                   second count checks that, and costs as much as the first)
  --jobs N         trainings at a time (default $jobs: a run with W workers uses W cores, and timings
                   are only comparable one at a time)
  --episodes N     evaluation episodes per policy and airframe (default $episodes, FACTS section 9)
  --validate-every N
                   validate the policy on the validation starts every N steps during training, a
                   multiple of the 10,000-step curve interval (l2f-train --keep-best-every; the
                   last policy is still what the study flies; 0: none; default $validate_every)
  --out DIR        study folder (default experiments/seed_study/<config name>)
  Environment: L2F_BIN (binaries, default build/bin).
USAGE
}
while (( $# > 0 )); do
  case "$1" in
    --config) config="$2"; shift 2 ;;
    --seeds) seeds="$2"; shift 2 ;;
    --steps) steps="$2"; shift 2 ;;
    --workers) workers="$2"; shift 2 ;;
    --jobs) jobs="$2"; shift 2 ;;
    --episodes) episodes="$2"; shift 2 ;;
    --validate-every) validate_every="$2"; shift 2 ;;
    --out) out="$2"; shift 2 ;;
    -h|--help) usage; exit 0 ;;
    --version) l2f_version; exit 0 ;;
    *) l2f_usage_error "unknown argument '$1'" ;;
  esac
done
[[ -r "$config" ]] || l2f_die "cannot read $config"
# The config's own length unless --steps says otherwise (config.proto's default is 1,000,000).
if [[ -z "$steps" ]]; then
  steps="$(sed -n 's/^total_steps:[[:space:]]*\([0-9]*\).*/\1/p' "$config" | tail -n 1)"
  steps="${steps:-1000000}"
fi
[[ "$seeds" =~ ^[1-9][0-9]*$ && "$steps" =~ ^[1-9][0-9]*$ && "$jobs" =~ ^[1-9][0-9]*$ && "$episodes" =~ ^[1-9][0-9]*$ ]] ||
  l2f_usage_error "--seeds, --steps, --jobs and --episodes take positive integers"
if ! [[ "$validate_every" =~ ^[0-9]+$ ]] || (( validate_every % 10000 != 0 )); then
  l2f_usage_error "--validate-every takes a multiple of 10000 (the curve interval), not '$validate_every'"
fi
for w in $workers; do [[ "$w" =~ ^[1-9][0-9]*$ ]] || l2f_usage_error "--workers takes positive integers, not '$w'"; done
out="${out:-$L2F_ROOT/experiments/seed_study/$(basename "$config" .textproto)}"
exp_need_bins l2f-train l2f-evaluator
# Debian's python3 (where python3-matplotlib installs), not one a version manager puts first.
python=/usr/bin/python3
[[ -x "$python" ]] || python="$(command -v python3)" || l2f_die "python3 is missing (apt-get install python3-matplotlib)"
mkdir -p "$out"
cp "$config" "$out/config.textproto"

for w in $workers; do
  echo "[$w update worker(s)] training $seeds seeds, $jobs at a time"
  train_args=""
  (( validate_every > 0 )) && train_args="--keep-best-every $validate_every"
  # shellcheck disable=SC2046
  L2F_RUNS="$out/runs" EXP_WORKERS="$w" EXP_TRAIN_ARGS="$train_args" exp_train_variant "w$w" "$out/config.textproto" "$steps" "$jobs" $(exp_seq "$seeds")
done

entries=()
for w in $workers; do
  for seed in $(exp_seq "$seeds"); do
    dir="$(L2F_RUNS="$out/runs" exp_run_dir "w$w" "$steps" "$seed")"
    for airframe in $airframes; do
      name="${airframe%%=*}" file="${airframe#*=}"
      if [[ ! -f "$dir/eval-$name.json" ]]; then
        "$L2F_BIN/l2f-evaluator" hover --policy "$dir/policy.pb" --config "$dir/config.textproto" --airframe "$file" \
          --episodes "$episodes" --seed 0 --no-trajectories --out "$dir/eval-$name.json" --log-level warn
      fi
      entries+=("$w:$seed:$name:$dir/eval-$name.json")
    done
    # The paper airframe again by the rules of the reference's own evaluation program (no
    # observation noise, no disturbances), the rules its published figures were measured by.
    if [[ ! -f "$dir/eval-paper-reference-rules.json" ]]; then
      "$L2F_BIN/l2f-evaluator" hover --policy "$dir/policy.pb" --config "$dir/config.textproto" \
        --episodes "$episodes" --seed 0 --no-trajectories --reference-rules --out "$dir/eval-paper-reference-rules.json" \
        --log-level warn
    fi
    entries+=("$w:$seed:paper-reference-rules:$dir/eval-paper-reference-rules.json")
  done
done

"$python" - "$out" "$(basename "$config")" "$steps" "${entries[@]}" <<'PY'
import json, statistics, sys
out, config, steps, entries = sys.argv[1], sys.argv[2], int(sys.argv[3]), sys.argv[4:]
runs = []
for e in entries:
    w, seed, airframe, path = e.split(":", 3)
    r = json.load(open(path))
    runs.append({"workers": int(w), "seed": int(seed), "airframe": airframe, "survival_rate": r["survival_rate"],
                 "final_position_error_m": r["final_position_error_m"], "position_rmse_m": r["position_rmse_m"]})
groups = {}
for r in runs:
    groups.setdefault((r["workers"], r["airframe"]), []).append(r)
summary = []
for (w, airframe), rs in sorted(groups.items()):
    errors = [r["final_position_error_m"] for r in rs if r["final_position_error_m"] is not None]
    summary.append({"workers": w, "airframe": airframe, "runs": len(rs),
                    "runs_survival_ge_0.95": sum(r["survival_rate"] >= 0.95 for r in rs),
                    "min_survival_rate": min(r["survival_rate"] for r in rs),
                    "median_final_position_error_m": statistics.median(errors) if errors else None})
json.dump({"config": config, "steps": steps, "runs": runs, "summary": summary}, open(f"{out}/results.json", "w"), indent=1)
fmt = lambda v: "none" if v is None else f"{v:.3f}"
lines = [f"# Seed study: {config}, {steps} steps, last policy, FACTS section 9 evaluation (100 test starts)", "",
         "| workers | airframe | runs with survival >= 0.95 | lowest survival | median final error [m] |",
         "|---|---|---|---|---|"]
lines += [f"| {s['workers']} | {s['airframe']} | {s['runs_survival_ge_0.95']} / {s['runs']} | {s['min_survival_rate']:.2f} "
          f"| {fmt(s['median_final_position_error_m'])} |" for s in summary]
lines += ["", "| workers | seed | " + " | ".join(f"{a} survival | {a} final error [m]" for a in sorted({r['airframe'] for r in runs})[::-1]) + " |",
          "|---|---|" + "---|---|" * len({r['airframe'] for r in runs})]
by_run = {}
for r in runs:
    by_run.setdefault((r["workers"], r["seed"]), {})[r["airframe"]] = r
for (w, seed), rs in sorted(by_run.items()):
    cells = [f"{rs[a]['survival_rate']:.2f} | {fmt(rs[a]['final_position_error_m'])}" for a in sorted(rs)[::-1]]
    lines.append(f"| {w} | {seed} | " + " | ".join(cells) + " |")
open(f"{out}/table.md", "w").write("\n".join(lines) + "\n")
print("\n".join(lines))
try:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
except ImportError:
    print("python3-matplotlib is missing: no plot (apt-get install python3-matplotlib)", file=sys.stderr)
    sys.exit(0)
fig, axes = plt.subplots(1, 2, figsize=(11, 4))
for (w, airframe), rs in sorted(groups.items()):
    rs = sorted(rs, key=lambda r: r["seed"])
    marker = "o" if airframe == "paper" else "s"
    axes[0].plot([r["seed"] for r in rs], [r["survival_rate"] for r in rs], marker=marker, label=f"{w} worker(s), {airframe} airframe")
    axes[1].plot([r["seed"] for r in rs], [r["final_position_error_m"] if r["final_position_error_m"] is not None else float("nan") for r in rs],
                 marker=marker, label=f"{w} worker(s), {airframe} airframe")
axes[0].axhline(0.95, color="grey", linestyle=":", linewidth=1)
axes[0].set(xlabel="seed", ylabel="survival rate", title="survival (FACTS 9, 100 episodes)", ylim=(-0.02, 1.02))
axes[1].set(xlabel="seed", ylabel="final position error [m]", title="final position error (survivors)")
axes[1].set_ylim(bottom=0)
for ax in axes:
    ax.grid(alpha=0.3)
axes[0].legend(fontsize=8)
fig.suptitle(f"{config}, {steps} steps, last policy")
fig.tight_layout()
fig.savefig(f"{out}/seed_study.svg")
PY
if (( validate_every > 0 )); then
  # shellcheck disable=SC2086
  "$python" "$L2F_ROOT/deploy/experiments/training_curves.py" "$out" "$steps" "$validate_every" $workers
fi
echo "seed study: $out/table.md, $out/seed_study.svg"
