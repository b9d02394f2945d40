"""The package version: a leaf module, so that a module recording the version in its output does not
import the package root (keep equal to ``version`` in pyproject.toml; tests/test_layering.py checks)."""

__version__ = "0.1.0"
