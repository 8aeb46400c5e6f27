# 3D Example 1 of the paper (Sec. 5.3): 2x2 grid on the Eq. (8) mold, optimized strategy.
mold: ../../molds/krogh2019-3d.yaml
ply: ../../plies/krogh2019-ex1.yaml
