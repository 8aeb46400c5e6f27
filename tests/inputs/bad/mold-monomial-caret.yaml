# A malformed monomial: a power without exponent.
name: bad-mold
surface:
  kind: polynomial
  terms:
    "1": 0.0815
    "x": 1.004
    "y": 1.089
    "x^": -3.667
  domain:
    x: [0.0, 0.45]
    y: [0.0, 0.45]
