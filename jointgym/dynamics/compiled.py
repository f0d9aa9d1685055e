"""The compiled solver kernel (``_kernel.c``: one joint and several joints), with an error that
says how to build it when a clone is used without installing it."""

from __future__ import annotations

import importlib
from pathlib import Path
from types import ModuleType


def compiled(name: str) -> ModuleType:
    """The extension module ``jointgym.dynamics.<name>``; ``ImportError`` naming the fix when it
    is not built."""
    try:
        return importlib.import_module(f"jointgym.dynamics.{name}")
    except ImportError as error:
        raise ImportError(
            f"jointgym's compiled solver ({name}) is not built in {Path(__file__).parent}: run "
            f"`make install` (or `pip install -e .`), which compiles it (gcc and the Python headers are "
            f"needed); {error}"
        ) from None
