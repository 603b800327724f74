"""Optional dependencies: imported when a feature needs them, with a one-line install hint when they
are missing (``import torchiso`` never needs them)."""

from __future__ import annotations

import importlib
from types import ModuleType

#: The pip distribution of each optional module whose name differs from it.
PIP_PACKAGES = {"cocoex": "coco-experiment"}


def importable(module: str) -> bool:
    """Whether ``import module`` succeeds (tried once: a failed import is not retried)."""
    try:
        importlib.import_module(module)
    except ImportError:
        return False
    return True


def pip_package(module: str) -> str:
    """The pip distribution that provides the top-level ``module``."""
    top = module.split(".")[0]
    return PIP_PACKAGES.get(top, top)


def install_hint(module: str, extra: str | None = None) -> str:
    """How to install ``module``: the ``torchiso[extra]`` that brings it, or its pip package. The
    requirement is in double quotes, which every shell (cmd and PowerShell too) passes whole."""
    package = pip_package(module)
    if extra:
        return f'pip install "torchiso[{extra}]" (or pip install {package})'
    return f"pip install {package}"


def require(module: str, purpose: str, extra: str | None = None) -> ModuleType:
    """``import module``, or an ``ImportError`` whose one line says what needs it and how to
    install it (:func:`install_hint`)."""
    try:
        return importlib.import_module(module)
    except ImportError as err:
        top = module.split(".")[0]
        # the module is there but one of its own imports is not: name that one as well
        broken = f" ({top} could not import {err.name})" if err.name and (
            err.name.split(".")[0] != top) else ""
        raise ImportError(f"{purpose} needs the module {top}{broken}: "
                          f"{install_hint(module, extra)}") from err
