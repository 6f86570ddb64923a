"""Public names of a package imported on first use, so that ``import vehsim`` stays cheap.

The pattern of scientific Python's SPEC 1 (``lazy_loader.attach``, used by scipy's top level):
the package lists where each name lives, and a module ``__getattr__`` imports it when it is
first read. ``from vehsim import simulate`` and ``vehsim.simulate`` work as with eager imports.
"""

import importlib
import sys


def attach(package: str, exports: dict[str, str], submodules: tuple[str, ...] = ()):
    """``(__getattr__, __dir__)`` of ``package`` for the names in ``exports`` and its ``submodules``.

    Parameters
    ----------
    package : str
        The package's ``__name__``.
    exports : dict of str to str
        Public name -> module it is defined in, relative to ``package`` (``".vehicle.batch"``).
    submodules : tuple of str
        Subpackages readable as attributes without importing them first (``vehsim.tires``).

    Returns
    -------
    __getattr__, __dir__ : callable
        To assign to the package's module-level ``__getattr__`` and ``__dir__``.
    """

    def __getattr__(name: str):
        if name in submodules:
            return importlib.import_module(f"{package}.{name}")
        if name not in exports:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        value = getattr(importlib.import_module(exports[name], package), name)
        setattr(sys.modules[package], name, value)   # later reads skip __getattr__
        return value

    def __dir__():
        return sorted(set(vars(sys.modules[package])) | set(exports) | set(submodules))

    return __getattr__, __dir__
