# A coefficient of 1e300: the mold would reach 1e299 m and overflow.
name: saddle
description: "Saddle z = 0.1 + 1.5(x-0.25)^2 - 1.5(y-0.25)^2"
surface:
  kind: polynomial
  terms:
    "1": 0.1
    "x": -0.75
    "x^2": 1.0e+300
    "y": 0.75
    "y^2": -1.5
  domain:
    x: [0.0, 0.5]
    y: [0.0, 0.5]
