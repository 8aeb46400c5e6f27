# A list instead of a mapping.
- optimization
- quality
