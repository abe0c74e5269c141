"""The package's version, in a module of its own so that any module can read it without importing the
package's ``__init__`` (which imports most of the package)."""

from importlib import metadata

try:
    __version__ = metadata.version("turnpoint-jax")  # the installed distribution's (pyproject.toml)
except metadata.PackageNotFoundError:  # a source tree used without installing it
    __version__ = "0+unknown"
