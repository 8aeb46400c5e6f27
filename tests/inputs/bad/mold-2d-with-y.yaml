# A 2D mold (no y range) with a y term.
name: bad-mold-2d
surface:
  kind: polynomial
  terms:
    "1": 0.01
    "x": 1.24
    "x*y": -5.45
  domain:
    x: [0.0, 0.16]
