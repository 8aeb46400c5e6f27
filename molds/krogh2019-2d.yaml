# The 2D mold of Krogh, Sherwood & Jakobsen (2019), Appendix A, Eq. (7).
# Highest point at x = 36.1 mm, z = 35.1 mm (the 2D seed point, Sec. 4.1).
name: krogh2019-2d
description: "Paper Eq. (7): z(x) = -17113x^5 + 5413x^4 - 440x^3 - 5.45x^2 + 1.24x + 0.01"
surface:
  kind: polynomial
  terms:            # monomial: coefficient; z in metres for x in metres
    "1": 0.01
    "x": 1.24
    "x^2": -5.45
    "x^3": -440
    "x^4": 5413
    "x^5": -17113
  domain:
    x: [0.0, 0.16]  # [m]; no y range: a 2D mold z(x)
