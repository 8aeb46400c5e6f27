# The top level is a bare string.
just a string
