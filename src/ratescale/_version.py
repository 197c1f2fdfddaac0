"""The package's version, on the bottom floor so that every module may name it."""

__version__ = "0.1.0"
