"""Lazy package exports (PEP 562), so importing a light submodule (a constant, an option helper)
does not pull the package's heavy siblings (numpy, shapely, pymavlink) in with it: the command
line's --help must start without them (issue 16)."""

from __future__ import annotations

import importlib
import sys
from typing import Callable


def lazy_exports(package: str, exports: dict[str, str]) -> tuple[Callable[[str], object], Callable[[], list[str]]]:
    """``__getattr__`` and ``__dir__`` for ``package`` whose public name -> submodule is ``exports``.

    A name is imported from its submodule on first access and then cached in the package, so
    ``from package import name`` and monkeypatching ``package.name`` behave as with eager imports."""

    def __getattr__(name: str) -> object:
        sub = exports.get(name)
        if sub is None:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        value = getattr(importlib.import_module(f"{package}.{sub}"), name)
        setattr(sys.modules[package], name, value)
        return value

    def __dir__() -> list[str]:
        return sorted(set(vars(sys.modules[package])) | set(exports))

    return __getattr__, __dir__


#: numpy's submodules (numpy's own lazy attributes, PEP 562) that scipy's array-API layer would
#: import without using them: numpy.f2py (with crackfortran and charset_normalizer), numpy.testing
#: (with unittest), numpy.ma, numpy.polynomial, numpy.random and numpy.ctypeslib: ~0.09 s of the
#: ~0.14 s of CPU ``import scipy.sparse`` takes (0.14 -> 0.05 s)
NUMPY_TOOL_MODULES = ("f2py", "testing", "ma", "polynomial", "random", "ctypeslib")


def import_scipy_array_api() -> None:
    """Import scipy's copy of numpy's namespace (``scipy._lib.array_api_compat.numpy``, which
    every scipy subpackage imports through ``scipy._lib._util``) without importing numpy's
    submodules NUMPY_TOOL_MODULES.

    Why: scipy >= 1.15 builds that namespace by ``from numpy import *`` and ``getattr`` over
    ``dir(numpy)``, and numpy lists its submodules in ``__all__`` and ``__dir__``, imported on
    first access: ``import scipy.sparse`` then loads numpy.f2py (the Fortran wrapper generator,
    and charset_normalizer with it), numpy.testing, numpy.ma and the others, which ``plan``
    does not use (or imports later through another library: numpy.random). Here numpy's
    ``__all__`` and ``__dir__`` leave those names out for the duration of that one import (no
    other thread runs: ``plan`` and ``batch`` call it first, before any thread or child process
    exists), and the copy gets a
    module ``__getattr__`` that hands out numpy's own on first access, so
    ``scipy._lib.array_api_compat.numpy.testing`` is numpy.testing as before, only imported when
    asked for. Nothing else changes: the same numpy functions in the copy, numpy restored at once.
    A no-op when the namespace is already imported, or where scipy has no such module (another
    scipy version: imported as it is)."""
    target = "scipy._lib.array_api_compat.numpy"
    if target in sys.modules:
        return
    import numpy

    skip = frozenset(NUMPY_TOOL_MODULES)
    d = vars(numpy)
    saved = {k: d[k] for k in ("__all__", "__dir__") if k in d}
    if "__all__" in saved:
        numpy.__all__ = [n for n in saved["__all__"] if n not in skip]
    if "__dir__" in saved:
        real_dir = saved["__dir__"]
        numpy.__dir__ = lambda: [n for n in real_dir() if n not in skip]
    try:
        clone = importlib.import_module(target)
    except ImportError:
        return
    finally:
        for k, v in saved.items():
            d[k] = v
    own = getattr(clone, "__getattr__", None)

    def __getattr__(name: str) -> object:
        if name in skip:
            value = getattr(numpy, name)
            setattr(clone, name, value)
            return value
        if own is not None:
            return own(name)
        raise AttributeError(f"module {target!r} has no attribute {name!r}")

    clone.__getattr__ = __getattr__
    names = getattr(clone, "__all__", None)
    if isinstance(names, list):
        clone.__all__ = sorted(set(names) | skip)
