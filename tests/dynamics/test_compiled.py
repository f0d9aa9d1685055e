"""A clone used without building its kernels says how to build them."""

from __future__ import annotations

import pytest

from jointgym.dynamics.compiled import compiled


def test_the_built_kernels_load() -> None:
    assert hasattr(compiled("_kernel"), "advance") and hasattr(compiled("_kernel"), "advance_joints")


def test_a_kernel_that_is_not_built_names_the_command_that_builds_it() -> None:
    with pytest.raises(ImportError, match=r"not built .*run `make install` \(or `pip install -e \.`\)"):
        compiled("_kernel_that_is_not_there")
