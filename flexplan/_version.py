"""flexplan's version: the one place it is written (``pyproject.toml`` reads it from here,
``[tool.setuptools.dynamic]``), so that ``flexplan`` need not import ``importlib.metadata``
(~50 ms of every process) to know it."""

__version__ = "0.1.0"
