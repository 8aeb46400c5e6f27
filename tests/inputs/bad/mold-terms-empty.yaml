# No terms at all.
name: bad-mold
surface:
  kind: polynomial
  terms: {}
  domain:
    x: [0.0, 0.45]
    y: [0.0, 0.45]
