# The same linear 2D plan with relaxed quality thresholds, to show inline overrides (same
# schema as a --settings file; these keys win over a settings file named by `settings:`).
# Not a recommendation: the paper's thresholds are the defaults.
description: "2D strip, linear strategy, relaxed thresholds (demonstrates overrides)"
mold: ../../molds/krogh2019-2d.yaml
ply: ../../plies/krogh2019-2d.yaml
strategy: linear
quality:
  max_contact_segments: 10   # [-]
  max_bridging_gap: 0.010    # [m]
  max_penetration: 0.010     # [m]
