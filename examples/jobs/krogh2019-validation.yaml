# The cable-vs-FE validation set-up of the paper (Sec. 5.2): 3x2 grid on the flat mold.
mold: ../../molds/flat-parallelogram.yaml
ply: ../../plies/krogh2019-validation.yaml
