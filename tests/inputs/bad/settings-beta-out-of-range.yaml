# A cone opening of 500 deg.
optimization:
  beta_deg: 500
