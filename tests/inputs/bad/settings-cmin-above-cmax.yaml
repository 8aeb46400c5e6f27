# c_min_seg above c_max_seg.
optimization:
  c_min_seg: 0.99
  c_max_seg: 0.9
