#!/usr/bin/env bash
# The paper's Figure 2 (issue 5): trains SEEDS policies with the constant reward alone and SEEDS
# with error-integral termination, flies 100 hover rollouts of each by the evaluation protocol
# (FACTS.md section 9), and writes experiments/figure2/{summary.json,figure2.svg,report.md}.
# Policies already trained (experiments/runs/<variant>/steps<N>/seed<S>/policy.pb) are reused.
set -euo pipefail
# shellcheck source=deploy/experiments/lib.sh
source "$(dirname "${BASH_SOURCE[0]}")/lib.sh"

seeds=10 steps=1000000 jobs="$(nproc 2>/dev/null || echo 2)" episodes=100 eval_seed=1000000
ei_config="" ei_name=error_integral
out="$L2F_ROOT/experiments/figure2"
usage() {
  cat <<USAGE
usage: deploy/experiments/figure2.sh [--seeds N] [--steps N] [--jobs N] [--episodes N] [--eval-seed S]
                                     [--error-integral-config FILE --error-integral-name NAME] [--out DIR]
  --seeds N      policies per variant, seeds 0 .. N-1 (default $seeds; the reported figures use 10)
  --steps N      training steps per policy (default $steps)
  --jobs N       trainings at a time (default: the number of cores, $jobs)
  --episodes N   hover rollouts per policy (default $episodes)
  --eval-seed S  fixed evaluation seed, the same for every policy (default $eval_seed)
  --error-integral-config FILE  the error-integral variant trains with this config instead of the
                 paper's (e.g. deploy/configs/precise.textproto); the constant-reward variant stays the
                 paper's config with error-integral termination off
  --error-integral-name NAME    its policies live under experiments/runs/NAME (required with the config)
  --out DIR      report folder (default $out)
  Environment: L2F_BIN (binaries, default build/bin), L2F_RUNS (trained policies, default experiments/runs).
USAGE
}
while (( $# > 0 )); do
  case "$1" in
    --seeds) seeds="$2"; shift 2 ;;
    --steps) steps="$2"; shift 2 ;;
    --jobs) jobs="$2"; shift 2 ;;
    --episodes) episodes="$2"; shift 2 ;;
    --eval-seed) eval_seed="$2"; shift 2 ;;
    --error-integral-config) ei_config="$2"; shift 2 ;;
    --error-integral-name) ei_name="$2"; shift 2 ;;
    --out) out="$2"; shift 2 ;;
    -h|--help) usage; exit 0 ;;
    --version) l2f_version; exit 0 ;;
    *) l2f_usage_error "unknown argument '$1'" ;;
  esac
done
[[ "$seeds" =~ ^[1-9][0-9]*$ && "$steps" =~ ^[1-9][0-9]*$ && "$jobs" =~ ^[1-9][0-9]*$ ]] ||
  l2f_usage_error "--seeds, --steps and --jobs take positive integers"
[[ -z "$ei_config" || "$ei_name" != error_integral ]] || l2f_usage_error "--error-integral-config needs an --error-integral-name of its own"
[[ -z "$ei_config" || -r "$ei_config" ]] || l2f_die "cannot read $ei_config"
[[ "$ei_name" =~ ^[A-Za-z0-9_.-]+$ ]] || l2f_usage_error "--error-integral-name takes letters, digits, _ . -"
exp_need_bins l2f-train l2f-evaluator l2f-report

mkdir -p "$out"
declare -A hover_files
for variant in constant_reward "$ei_name"; do
  config="$out/$variant.textproto"
  if [[ "$variant" == constant_reward || -z "$ei_config" ]]; then
    exp_variant_config "$variant" "$config"
  else
    cp "$ei_config" "$config"
    grep -q 'error_integral_termination: *true' "$config" ||
      l2f_die "$ei_config does not turn error-integral termination on"
  fi
  echo "[$variant] training $seeds policies, $jobs at a time"
  # shellcheck disable=SC2046
  exp_train_variant "$variant" "$config" "$steps" "$jobs" $(exp_seq "$seeds")
  files=()
  for seed in $(exp_seq "$seeds"); do
    dir="$(exp_run_dir "$variant" "$steps" "$seed")"
    echo "[$variant] hover benchmark of seed $seed ($episodes episodes)"
    "$L2F_BIN/l2f-evaluator" hover --policy "$dir/policy.pb" --config "$dir/config.textproto" \
      --episodes "$episodes" --seed "$eval_seed" --out "$dir/hover.json" --log-level warn
    files+=("seed$seed=$dir/hover.json")
  done
  hover_files[$variant]="${files[*]}"
done

ei_threshold="$(sed -n 's/^ *position_error_integral_threshold: *\([0-9.eE+-]*\).*/\1/p' "$out/$ei_name.textproto" | head -n 1)"
ei_description="${ei_name/error_integral/paper} config, threshold ${ei_threshold:-0.6} m s"
# shellcheck disable=SC2086
"$L2F_BIN/l2f-report" figure2 --error-integral-description "$ei_description" --constant-reward ${hover_files[constant_reward]} \
  --error-integral ${hover_files[$ei_name]} --out "$out"
echo "Figure 2: $out/report.md"
