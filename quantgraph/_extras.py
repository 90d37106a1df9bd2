"""Optional extras: a missing one is a one-line error that names the ``pip install`` to run."""

from __future__ import annotations

import importlib


class MissingExtra(ImportError):
    """An optional dependency is not installed."""


def require(module: str, extra: str, what: str):
    """Import ``module`` for ``what``, or raise ``MissingExtra`` naming ``pip install 'quantgraph[extra]'``."""
    try:
        return importlib.import_module(module)
    except ImportError:
        raise MissingExtra(f"{what} needs {module.split('.')[0]}, which is not installed: "
                           f"pip install 'quantgraph[{extra}]'") from None
