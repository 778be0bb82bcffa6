# shellcheck shell=bash
# Shared by deploy/experiments/*.sh (sourced, not run): training the policies of a variant and
# running benchmarks on them, with as many trainings at a time as asked.
# shellcheck source=deploy/common.sh
source "$(dirname "${BASH_SOURCE[0]}")/../common.sh"
L2F_RUNS="${L2F_RUNS:-$L2F_ROOT/experiments/runs}"


exp_need_bins() {
  local b
  for b in "$@"; do
    [[ -x "$L2F_BIN/$b" ]] || l2f_die "$L2F_BIN/$b is missing: build first (deploy/setup.sh) or set L2F_BIN"
  done
}

# exp_variant_config NAME OUT_FILE: the run config of a variant. error_integral is the paper's
# config; constant_reward is the same with error-integral termination off (FACTS section 6);
# any other name must be a readable config file path given as NAME=FILE to exp_train_variant.
exp_variant_config() {
  local name="$1" out="$2" paper="$L2F_ROOT/deploy/configs/paper.textproto"
  case "$name" in
    error_integral) cp "$paper" "$out" ;;
    constant_reward)
      sed 's/error_integral_termination: true/error_integral_termination: false/' "$paper" >"$out"
      grep -q 'error_integral_termination: false' "$out" || l2f_die "could not turn the error integral off in $paper"
      ;;
    *) l2f_die "unknown variant $name" ;;
  esac
}

# exp_run_dir VARIANT STEPS SEED: where that policy lives.
exp_run_dir() { echo "$L2F_RUNS/$1/steps$2/seed$3"; }

# exp_train_variant VARIANT CONFIG STEPS JOBS SEED...: trains every seed whose policy.pb is
# missing, JOBS at a time (each trainer on EXP_WORKERS update worker threads, default 1, with the
# further l2f-train flags of EXP_TRAIN_ARGS), logs in the run folders. The
# experiments need only the policies: no periodic checkpoints and no replay buffer in the final
# one (a full checkpoint is about 240 MB per run).
exp_train_variant() {
  local variant="$1" config="$2" steps="$3" jobs="$4"; shift 4
  local seed dir running=0 failed=0
  for seed in "$@"; do
    dir="$(exp_run_dir "$variant" "$steps" "$seed")"
    if [[ -f "$dir/policy.pb" ]]; then
      echo "  $variant seed $seed: trained already ($dir/policy.pb)"
      continue
    fi
    mkdir -p "$dir"
    cp "$config" "$dir/config.textproto"
    echo "  $variant seed $seed: training $steps steps (log $dir/train.log)"
    # EXP_TRAIN_ARGS is split into its flags.
    # shellcheck disable=SC2086
    "$L2F_BIN/l2f-train" --config "$dir/config.textproto" --seed "$seed" --steps "$steps" --out "$dir" \
      --workers "${EXP_WORKERS:-1}" --checkpoint-interval 0 --no-replay-in-checkpoint ${EXP_TRAIN_ARGS:-} \
      >"$dir/train.log" 2>&1 &
    running=$((running + 1))
    if (( running >= jobs )); then
      wait -n || failed=$((failed + 1))
      running=$((running - 1))
    fi
  done
  while (( running > 0 )); do
    wait -n || failed=$((failed + 1))
    running=$((running - 1))
  done
  (( failed == 0 )) || l2f_die "$failed training run(s) of $variant failed: see train.log in $L2F_RUNS/$variant/steps$steps"
}

# exp_seq N: 0 .. N-1
exp_seq() { seq 0 $(( $1 - 1 )); }
