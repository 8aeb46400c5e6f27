#!/usr/bin/env bash
# targets -> grippers lifted above their targets -> simulate, in one pipe.
#
#   examples/targets_to_simulate.sh MOLD PLY [LIFT_M]
#
# Computes the gripper targets (JSON on stdout), moves every gripper LIFT_M metres
# (default 0.030: 30 mm) straight up from its target, and hangs the ply from there with
# `flexplan simulate --grippers -`. The ply state JSON goes to stdout, messages to stderr;
# the exit code is flexplan's (2 invalid input, 1 internal error), 0 when all went well.
#
# The middle step is plain Python so the script runs wherever flexplan does; with jq it is
#   jq -c --argjson lift 0.030 '.targets | map_values([.[0], .[1], .[2] + $lift])'
#
# FLEXPLAN and PYTHON name the commands to use (defaults: flexplan, python3).
set -euo pipefail

usage="usage: $(basename "$0") MOLD PLY [LIFT_M]"
mold=${1:?$usage}
ply=${2:?$usage}
lift=${3:-0.030}
flexplan=${FLEXPLAN:-flexplan}
python=${PYTHON:-python3}

lift_targets='
import json, sys
lift = float(sys.argv[1])
doc = json.load(sys.stdin)
pos = {gid: [x, y, z + lift] for gid, (x, y, z) in doc["targets"].items()}
json.dump(pos, sys.stdout)
'

# The targets first on their own, so that a bad input stops here with one message and
# flexplan's exit code instead of feeding an empty document down the pipe.
targets=$("$flexplan" targets "$mold" --ply "$ply" --no-net --quiet)
printf '%s\n' "$targets" \
    | "$python" -c "$lift_targets" "$lift" \
    | "$flexplan" simulate "$mold" --ply "$ply" --grippers - --quiet
