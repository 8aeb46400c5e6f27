# An unknown key in the quality section.
quality:
  max_wrinkles: 0
