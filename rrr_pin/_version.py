"""The package's version (its own module, so that every module can name it without
importing the package's top, which imports everything)."""

__all__ = ["__version__"]

__version__ = "0.1.0"
