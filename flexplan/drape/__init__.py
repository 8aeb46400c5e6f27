"""The incremental draping optimizer (paper Sec. 4) and its settings."""
