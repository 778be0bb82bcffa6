#!/usr/bin/env bash
# The paper's Table 1 in simulation (issue 5): flies the figure eight (FACTS.md section 5) at
# 15 s ("slow") and 5.5 s ("normal") per cycle with the error-integral policies of figure2.sh
# (trained here if missing) and with the geometric baseline controller, by the tracking
# protocol of FACTS section 9, and writes experiments/table1/{table1.json,table1.md,tracking.svg}.
set -euo pipefail
# shellcheck source=deploy/experiments/lib.sh
source "$(dirname "${BASH_SOURCE[0]}")/lib.sh"

seeds=10 steps=1000000 jobs="$(nproc 2>/dev/null || echo 2)" cycles=2 eval_seed=1000000 variant=error_integral
config_file=""
out="$L2F_ROOT/experiments/table1"
usage() {
  cat <<USAGE
usage: deploy/experiments/table1.sh [--seeds N] [--steps N] [--jobs N] [--cycles N] [--config FILE --name NAME] [--out DIR]
  --seeds N      policies, seeds 0 .. N-1 (default $seeds)
  --steps N      training steps per policy (default $steps)
  --jobs N       trainings at a time when policies are missing (default $jobs)
  --cycles N     figure-eight cycles after the 2 s ramp (default $cycles)
  --config FILE  train and fly policies of this config instead (e.g. deploy/configs/precise.textproto),
  --name NAME    stored under experiments/runs/NAME (default: the paper's error_integral policies)
  --eval-seed S  observation-noise seed of the tracking runs (default $eval_seed)
  --out DIR      report folder (default $out)
USAGE
}
while (( $# > 0 )); do
  case "$1" in
    --seeds) seeds="$2"; shift 2 ;;
    --steps) steps="$2"; shift 2 ;;
    --jobs) jobs="$2"; shift 2 ;;
    --cycles) cycles="$2"; shift 2 ;;
    --config) config_file="$2"; shift 2 ;;
    --name) variant="$2"; shift 2 ;;
    --eval-seed) eval_seed="$2"; shift 2 ;;
    --out) out="$2"; shift 2 ;;
    -h|--help) usage; exit 0 ;;
    --version) l2f_version; exit 0 ;;
    *) l2f_usage_error "unknown argument '$1'" ;;
  esac
done
[[ "$seeds" =~ ^[1-9][0-9]*$ && "$steps" =~ ^[1-9][0-9]*$ && "$jobs" =~ ^[1-9][0-9]*$ && "$cycles" =~ ^[0-9]+$ ]] ||
  l2f_usage_error "--seeds, --steps, --jobs and --cycles take non-negative integers"
[[ -z "$config_file" || "$variant" != error_integral ]] || l2f_usage_error "--config needs a --name of its own"
exp_need_bins l2f-train l2f-evaluator l2f-report

mkdir -p "$out"
config="$out/$variant.textproto"
if [[ -n "$config_file" ]]; then
  [[ -r "$config_file" ]] || l2f_die "cannot read $config_file"
  cp "$config_file" "$config"
else
  exp_variant_config "$variant" "$config"
fi
echo "[$variant] policies: $seeds seeds of $steps steps"
# shellcheck disable=SC2046
exp_train_variant "$variant" "$config" "$steps" "$jobs" $(exp_seq "$seeds")

slow=() normal=()
for seed in $(exp_seq "$seeds"); do
  dir="$(exp_run_dir "$variant" "$steps" "$seed")"
  for case_ in slow normal; do
    interval=15; [[ "$case_" == normal ]] && interval=5.5
    echo "[$variant] seed $seed: figure eight at $interval s per cycle"
    "$L2F_BIN/l2f-evaluator" tracking --policy "$dir/policy.pb" --config "$dir/config.textproto" \
      --interval-s "$interval" --cycles "$cycles" --seed "$eval_seed" --out "$dir/tracking_$case_.json" --log-level warn
  done
  slow+=("seed$seed=$dir/tracking_slow.json")
  normal+=("seed$seed=$dir/tracking_normal.json")
done
baseline="$out/baseline"
mkdir -p "$baseline"
for case_ in slow normal; do
  interval=15; [[ "$case_" == normal ]] && interval=5.5
  echo "[baseline] geometric controller at $interval s per cycle"
  "$L2F_BIN/l2f-evaluator" tracking --controller geometric --config "$config" --interval-s "$interval" \
    --cycles "$cycles" --seed "$eval_seed" --out "$baseline/tracking_$case_.json" --log-level warn
done

"$L2F_BIN/l2f-report" table1 --slow "${slow[@]}" --normal "${normal[@]}" \
  --baseline-slow "geometric=$baseline/tracking_slow.json" --baseline-normal "geometric=$baseline/tracking_normal.json" \
  --description "constant reward, $variant policies (this project)" --out "$out"
echo "Table 1: $out/table1.md"
