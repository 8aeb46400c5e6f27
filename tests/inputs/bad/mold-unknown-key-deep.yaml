# An unknown key three levels down (surface.domain.z).
name: bad-mold
surface:
  kind: polynomial
  terms:
    "1": 0.0815
    "x": 1.004
    "y": 1.089
    "x^2": -3.667
  domain:
    x: [0.0, 0.45]
    y: [0.0, 0.45]
    z: [0.0, 0.1]
