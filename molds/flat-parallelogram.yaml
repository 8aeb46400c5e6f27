# The flat validation mold of Sec. 5.2 (Fig. 16). The mold is a plane; its parallelogram
# shape (mold shear angle 20 deg) is the prescribed boundary, carried by the explicit
# target points of plies/krogh2019-validation.yaml.
name: flat-parallelogram
description: "Flat mold z = 0 of the cable-vs-FE validation (paper Sec. 5.2)"
surface:
  kind: polynomial
  terms:
    "1": 0.0
  domain:
    x: [0.0, 0.6]
    y: [0.0, 0.4]
