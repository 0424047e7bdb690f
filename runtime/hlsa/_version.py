"""The version of the hlsa runtime (that of the grammarc distribution)."""

__version__ = "0.1.0"
