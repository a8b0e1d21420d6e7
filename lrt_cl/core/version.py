"""The package version: a leaf module, so that importing it closes no circle."""
__version__ = "0.1.0"
