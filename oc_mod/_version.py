"""The package's version, on its own so that any layer can name it without the package."""

__version__ = "0.3.0"
