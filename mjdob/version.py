"""The package version, in a module of its own: the result files record it, and nothing
below the top-level package should import that package."""
__version__ = "0.1.0"
