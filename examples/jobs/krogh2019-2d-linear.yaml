# The 2D strip of the paper (Sec. 3.2) with the linear strategy: straight-line paths to the
# targets, planned in about a second. With the paper's quality thresholds this plan is
# infeasible today (exit 3, plan.json with diagnostics).
mold: ../../molds/krogh2019-2d.yaml
ply: ../../plies/krogh2019-2d.yaml
strategy: linear
