"""Optional dependencies: imported when a feature needs them, with a one-line install hint when they
are missing (``import torchiso`` never needs them)."""

from __future__ import annotations

import importlib
from types import ModuleType


def require(module: str, purpose: str, extra: str | None = None) -> ModuleType:
    """``import module``, or an ``ImportError`` whose one line says what needs it and how to
    install it: ``pip install 'torchiso[extra]'`` (or the package itself)."""
    try:
        return importlib.import_module(module)
    except ImportError as err:  # pragma: no cover - depends on the environment
        package = module.split(".")[0]
        hint = f"pip install 'torchiso[{extra}]' (or pip install {package})" if extra else (
            f"pip install {package}")
        raise ImportError(f"{purpose} needs {package}: {hint}") from err
