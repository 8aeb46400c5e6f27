# A controller rate of 0 Hz.
motion:
  rate_hz: 0
