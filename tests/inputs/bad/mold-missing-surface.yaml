# The surface is missing.
name: bad-mold
description: no surface
