# The top level is a list, not a mapping.
- name: bad
- surface: {}
