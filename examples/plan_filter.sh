#!/usr/bin/env bash
# plan --json -> a filter on the summary: one line "status ... max target error ... mm".
#
#   examples/plan_filter.sh MOLD PLY OUTDIR [more plan options, e.g. --strategy linear]
#
# Exit code: plan's own when it failed (2 invalid input, 1 internal error, 130
# interrupted; its message is on stderr), else 0 when the plan is ok and 3 when it is not
# (infeasible: OUTDIR/plan.json has the diagnostics).
#
# The filter is plain Python so the script runs wherever flexplan does; with jq it is
#   jq -r '"status \(.status)  max target error \(.max_target_error_mm) mm"'
#
# FLEXPLAN and PYTHON name the commands to use (defaults: flexplan, python3).
set -u

usage="usage: $(basename "$0") MOLD PLY OUTDIR [plan options...]"
if [ $# -lt 3 ]; then
    echo "$usage" >&2
    exit 2
fi
mold=$1 ply=$2 out=$3
shift 3
flexplan=${FLEXPLAN:-flexplan}
python=${PYTHON:-python3}

summary_filter='
import json, sys
text = sys.stdin.read()
if not text.strip():
    sys.exit(1)  # plan printed no summary; its message is on stderr
s = json.loads(text)
status, error_mm, reason = s["status"], s["max_target_error_mm"], s.get("reason")
print(f"status {status}  max target error {error_mm:.2f} mm" + (f"  ({reason})" if reason else ""))
sys.exit(0 if status == "ok" else 3)
'

"$flexplan" plan "$mold" --ply "$ply" -o "$out" --json --quiet "$@" \
    | "$python" -c "$summary_filter"
codes=("${PIPESTATUS[@]}")
if [ "${codes[0]}" -ne 0 ] && [ "${codes[0]}" -ne 3 ]; then
    exit "${codes[0]}"
fi
exit "${codes[1]}"
