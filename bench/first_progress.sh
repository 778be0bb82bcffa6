#!/usr/bin/env bash
# How soon the main job shows what it is doing (issue 10's bar: the first progress line within
# 5 s on a machine with everything built): runs deploy/train.sh (setup included, so its no-op
# path is timed too) with a short run and prints one JSON line with the seconds from the start
# to its first output line, to its first progress line, and to its end.
#   bench/first_progress.sh [--steps S] [--config F] [--out DIR]
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/../deploy/common.sh"
steps=40000 config="$L2F_ROOT/deploy/configs/paper.textproto" out="${TMPDIR:-/tmp}/l2f-first-progress-$$"
while [[ $# -gt 0 ]]; do
  case "$1" in
    --steps) steps="$2"; shift 2 ;;
    --config) config="$2"; shift 2 ;;
    --out) out="$2"; shift 2 ;;
    -h|--help) l2f_help; exit 0 ;;
    --version) l2f_version; exit 0 ;;
    *) l2f_usage_error "unknown argument '$1'" ;;
  esac
done
[[ -x "$L2F_BIN/l2f-learner" ]] || l2f_die "no $L2F_BIN/l2f-learner: run deploy/setup.sh first"
rm -rf "$out"
mkdir -p "$out"
start=$(date +%s.%N)
# Every output line with its arrival time.
"$L2F_ROOT/deploy/train.sh" --steps "$steps" --config "$config" --run-dir "$out/run" 2>&1 |
  while IFS= read -r line; do printf '%s\t%s\n' "$(date +%s.%N)" "$line"; done >"$out/output.tsv"
end=$(date +%s.%N)
python3 - "$out/output.tsv" "$start" "$end" <<'PY'
import json, sys
path, start, end = sys.argv[1], float(sys.argv[2]), float(sys.argv[3])
rows = [line.rstrip("\n").split("\t", 1) for line in open(path) if "\t" in line]
first = float(rows[0][0]) - start if rows else None
progress = next((float(t) - start for t, text in rows if " steps/s" in text and "ETA" in text), None)
print(json.dumps({"first_output_line_s": round(first, 2) if first is not None else None,
                  "first_progress_line_s": round(progress, 2) if progress is not None else None,
                  "total_s": round(end - start, 2), "output_lines": len(rows)}))
PY
