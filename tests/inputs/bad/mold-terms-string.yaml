# terms is a string, not a mapping.
name: bad-mold
surface:
  kind: polynomial
  terms: "x^2 + y^2"
  domain:
    x: [0.0, 0.45]
    y: [0.0, 0.45]
