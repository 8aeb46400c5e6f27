# a file of only comments
# no content at all
