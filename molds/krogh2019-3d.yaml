# The 3D mold of Krogh, Sherwood & Jakobsen (2019), Appendix A, Eq. (8).
# Table A.1's z values are all Eq. (8) + 0.0815 m, so the paper's mold carries that offset.
name: krogh2019-3d
description: "Paper Eq. (8) + 0.0815 m; Gaussian curvature between -25 and 23 m^-2"
surface:
  kind: polynomial
  terms:
    "1": 0.0815
    "x": 1.004
    "y": 1.089
    "x^2": -3.667
    "x*y": -4.4
    "y^2": -3.75
    "x^3": 3.086
    "x^2*y": 8.889
    "y^3": 4.321
  domain:
    x: [0.0, 0.45]  # [m]
    y: [0.0, 0.45]  # [m]
