#!/usr/bin/env python3
"""What training did in each run of a seed study, and when a failing run's policy went wrong.

Reads every OUT/runs/w<W>/steps<N>/seed<S>/ of deploy/experiments/seed_study.sh: curve.jsonl
(l2f-train's learning curve, learner/include/l2f/learner/curve.hpp: episode length, critic loss,
start-state Q, actor saturation, validation survival when the study validates) and eval-paper.json
(the last policy on the FACTS.md section 9 test starts). Writes OUT/training.md and
OUT/training.json (one row per run, and the mean of each quantity over the runs that fly and over
those that fail) and OUT/training.svg (each quantity over training, failing runs in red).

A run "flies" when its last policy survives >= 0.95 of the test episodes (the every-seed bar).
"Went wrong at" is the first of the validations after the last one at >= 0.95, when the last
validation is below it: the step at which the run's policy last stopped flying on the validation
starts (FACTS section 9 rules, 100 other starts); none when its last validation flies or when no
validation ever did. The last policy's own validation (eval.json, written when the run keeps its
best policy) is the last of them, at the run's last step.
"""
import json
import math
import os
import statistics
import sys

FLIES = 0.95
# Quantities at the end of training: the mean over the last records covering this many steps.
END_WINDOW_STEPS = 50_000


def load_curve(path):
    records = []
    with open(path) as f:
        for line in f:
            line = line.strip()
            if line:
                records.append(json.loads(line))
    return records


def number(v):
    return float("nan") if v is None else float(v)


def mean_at_end(records, key):
    if not records:
        return float("nan")
    last = records[-1]["step"]
    values = [number(r.get(key)) for r in records if r["step"] > last - END_WINDOW_STEPS]
    values = [v for v in values if math.isfinite(v)]
    return statistics.fmean(values) if values else float("nan")


# How training episodes ended (curve.jsonl's episodes_terminated_* and episodes_truncated): the box
# (position limit), a velocity limit, an error integral, the time limit.
ENDINGS = {
    "box": ["episodes_terminated_position"],
    "velocity": ["episodes_terminated_linear_velocity", "episodes_terminated_angular_velocity"],
    "error_integral": ["episodes_terminated_position_error_integral",
                       "episodes_terminated_orientation_error_integral"],
    "time_limit": ["episodes_truncated"],
}
LATE_WINDOW_STEPS = 200_000


def late_endings(records):
    """The share of the episodes that ended in the last LATE_WINDOW_STEPS by each way of ending;
    None for each when the curve does not count them (a curve from before they were counted)."""
    if not records:
        return {name: None for name in ENDINGS}
    last = records[-1]["step"]
    late = [r for r in records if r["step"] > last - LATE_WINDOW_STEPS]
    if any(r.get(key) is None for r in late for keys in ENDINGS.values() for key in keys):
        return {name: None for name in ENDINGS}
    counts = {name: sum(float(r[key]) for r in late for key in keys) for name, keys in ENDINGS.items()}
    total = sum(counts.values())
    return {name: (count / total if total > 0 else None) for name, count in counts.items()}


def validation_history(records, interval, final_validation=None):
    """(step, survival) of each validation: l2f-train validates at the multiples of its interval
    but not at its last step, and the records between carry the newest value on (so the last
    record, at the last step, repeats the validation before it). The last policy is validated
    when the run delivers (eval.json's selection.final_policy_validation, `final_validation`):
    it closes the history at the last step, so that a policy that went wrong after the last
    periodic validation is seen to."""
    last = records[-1]["step"] if records else None
    history = [(r["step"], float(r["validation_survival_rate"])) for r in records
               if r.get("validation_survival_rate") is not None and r["step"] % interval == 0 and r["step"] != last]
    if final_validation is not None and last is not None:
        history.append((last, float(final_validation)))
    return history


def final_policy_validation(directory):
    """The last policy's survival on the validation starts, from the run's eval.json (written when
    l2f-train keeps the best policy); None without one."""
    path = os.path.join(directory, "eval.json")
    if not os.path.exists(path):
        return None
    validation = json.load(open(path)).get("selection", {}).get("final_policy_validation", {})
    return validation.get("survival_rate")


def analyse_run(workers, seed, directory, interval):
    curve_path = os.path.join(directory, "curve.jsonl")
    eval_path = os.path.join(directory, "eval-paper.json")
    if not os.path.exists(curve_path) or not os.path.exists(eval_path):
        return None
    records = load_curve(curve_path)
    evaluation = json.load(open(eval_path))
    history = validation_history(records, interval, final_policy_validation(directory))
    # None when the last validation flies, and when none ever did (nothing went wrong: it never
    # went right).
    went_wrong = None
    if history and history[-1][1] < FLIES:
        flying = [k for k, (_, s) in enumerate(history) if s >= FLIES]
        if flying:
            went_wrong = history[flying[-1] + 1][0]
    late = [s for step, s in history if step > history[-1][0] - 200_000] if history else []
    endings = late_endings(records)
    return {
        "workers": workers,
        "seed": seed,
        "survival_rate": evaluation["survival_rate"],
        "final_position_error_m": evaluation["final_position_error_m"],
        "flies": evaluation["survival_rate"] >= FLIES,
        "mean_episode_steps_end": mean_at_end(records, "mean_episode_steps"),
        "critic_loss_end": mean_at_end(records, "critic_loss"),
        "start_q_mean_end": mean_at_end(records, "start_q_mean"),
        "start_q_min_end": mean_at_end(records, "start_q_min"),
        "actor_saturation_end": mean_at_end(records, "actor_saturation"),
        "mean_target_q_end": mean_at_end(records, "mean_target_q"),
        "validations": len(history),
        "validations_flying": sum(s >= FLIES for _, s in history),
        "late_validations_flying": (sum(s >= FLIES for s in late) / len(late)) if late else None,
        "first_flying_step": next((step for step, s in history if s >= FLIES), None),
        "went_wrong_at_step": went_wrong,
        "late_ended_by_box": endings["box"],
        "late_ended_by_velocity": endings["velocity"],
        "late_ended_by_error_integral": endings["error_integral"],
        "late_ended_by_time_limit": endings["time_limit"],
        "curve": records,
    }


def fmt(v, digits=2):
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "-"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, int):
        return f"{v:,}"
    return f"{v:.{digits}f}"


COLUMNS = [
    ("survival_rate", "last policy survival", 2),
    ("final_position_error_m", "final error [m]", 3),
    ("mean_episode_steps_end", "episode length at end [steps]", 0),
    ("critic_loss_end", "critic loss at end", 3),
    ("start_q_mean_end", "start Q at end", 1),
    ("start_q_min_end", "lowest start Q at end", 1),
    ("actor_saturation_end", "actor saturation at end", 3),
    ("validations_flying", "validations >= 0.95", 0),
    ("late_validations_flying", "share of the last 200k steps' validations >= 0.95", 2),
    ("first_flying_step", "first validation >= 0.95 [step]", 0),
    ("went_wrong_at_step", "went wrong at [step]", 0),
    ("late_ended_by_box", "last 200k steps' episodes ended by the box", 2),
    ("late_ended_by_error_integral", "... by an error integral", 2),
    ("late_ended_by_time_limit", "... by the time limit", 2),
]
# The columns averaged over the runs that fly and over those that fail.
SUMMARY = [c for c in COLUMNS if c[0] not in ("survival_rate", "final_position_error_m",
                                              "first_flying_step", "went_wrong_at_step")]


def main():
    if len(sys.argv) < 4 or int(sys.argv[3]) < 1:
        print("usage: training_curves.py OUT STEPS VALIDATION_INTERVAL_STEPS [W ...]", file=sys.stderr)
        sys.exit(2)
    out, steps, interval = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
    workers = [int(w) for w in sys.argv[4:]] or [1, 2]
    runs = []
    for w in workers:
        base = os.path.join(out, "runs", f"w{w}", f"steps{steps}")
        if not os.path.isdir(base):
            continue
        for name in sorted(os.listdir(base), key=lambda n: int(n[4:]) if n[4:].isdigit() else -1):
            if name.startswith("seed") and name[4:].isdigit():
                r = analyse_run(w, int(name[4:]), os.path.join(base, name), interval)
                if r:
                    runs.append(r)
    if not runs:
        print(f"training_curves.py: no run with curve.jsonl and eval-paper.json under {out}/runs", file=sys.stderr)
        sys.exit(1)
    groups = {"flies": [r for r in runs if r["flies"]], "fails": [r for r in runs if not r["flies"]]}
    summary = {}
    for name, rs in groups.items():
        summary[name] = {"runs": len(rs)}
        for key, _, _ in SUMMARY:
            values = [number(r[key]) for r in rs if r[key] is not None and math.isfinite(number(r[key]))]
            summary[name][key] = statistics.fmean(values) if values else None
    lines = [f"# What training did: {steps} steps per run, FACTS section 9 (last policy on the test starts)", "",
             "Quantities \"at end\" are means over the last 50,000 steps' curve records; start Q is min(Q1, Q2) "
             "at 256 evaluation starts, at most 1 / (1 - gamma) (learner/include/l2f/learner/diagnostics.hpp).", "",
             "| workers | seed | " + " | ".join(title for _, title, _ in COLUMNS) + " |",
             "|---|---|" + "---|" * len(COLUMNS)]
    for r in sorted(runs, key=lambda r: (r["workers"], r["seed"])):
        lines.append(f"| {r['workers']} | {r['seed']} | " + " | ".join(fmt(r[k], d) for k, _, d in COLUMNS) + " |")
    lines += ["", "| runs | count | " + " | ".join(title for _, title, _ in SUMMARY) + " |",
              "|---|---|" + "---|" * len(SUMMARY)]
    for name in ("flies", "fails"):
        s = summary[name]
        lines.append(f"| {name} | {s['runs']} | " + " | ".join(fmt(s[k], d) for k, _, d in SUMMARY) + " |")
    open(os.path.join(out, "training.md"), "w").write("\n".join(lines) + "\n")
    json.dump({"steps": steps, "summary": summary, "runs": [{k: v for k, v in r.items() if k != "curve"} for r in runs]},
              open(os.path.join(out, "training.json"), "w"), indent=1)
    print("\n".join(lines))
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        print("python3-matplotlib is missing: no plot (apt-get install python3-matplotlib)", file=sys.stderr)
        return
    panels = [("mean_episode_steps", "mean training episode [steps]"), ("critic_loss", "critic loss"),
              ("start_q_mean", "start Q, mean"), ("start_q_min", "start Q, lowest"),
              ("actor_saturation", "actor saturation"), ("validation_survival_rate", "validation survival")]
    fig, axes = plt.subplots(2, 3, figsize=(15, 8))
    for r in runs:
        steps_axis = [c["step"] for c in r["curve"]]
        for ax, (key, _) in zip(axes.flat, panels):
            ax.plot(steps_axis, [number(c.get(key)) for c in r["curve"]], color="tab:blue" if r["flies"] else "tab:red",
                    alpha=0.5, linewidth=0.8, linestyle="-" if r["workers"] == 1 else "--")
    for ax, (key, title) in zip(axes.flat, panels):
        ax.set(title=title, xlabel="environment step")
        ax.grid(alpha=0.3)
        if key == "critic_loss":
            ax.set_yscale("log")
    axes.flat[5].axhline(FLIES, color="grey", linestyle=":", linewidth=1)
    fig.suptitle("blue: the last policy flies (>= 0.95), red: it fails; solid 1 update worker, dashed 2")
    fig.tight_layout()
    fig.savefig(os.path.join(out, "training.svg"))
    print(f"training curves: {os.path.join(out, 'training.md')}, {os.path.join(out, 'training.svg')}")


if __name__ == "__main__":
    main()
