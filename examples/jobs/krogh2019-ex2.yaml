# 3D Example 2 of the paper (Sec. 5.4): 3x2 grid, optimized strategy, with a wall-clock
# budget per job so one slow kit cannot hold a batch slot for ever.
mold: ../../molds/krogh2019-3d.yaml
ply: ../../plies/krogh2019-ex2.yaml
strategy: optimized
optimization:
  max_wall_time: 1500  # [s]; the plan takes 690-760 s on a 2-core machine running other plans
