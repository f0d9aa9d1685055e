"""The scoring recipes of the docs (the README's on one joint, docs/beam-chain.md's on several)
run as written and print the figure their comment gives."""

from __future__ import annotations

import contextlib
import io
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


def recipe(page: Path) -> str:
    """The page's Python block that scores a policy with the rollout."""
    blocks = re.findall(r"```python\n(.*?)```", page.read_text(), flags=re.S)
    (block,) = [b for b in blocks if "rollout(" in b and "print(" in b]
    return block


@pytest.mark.parametrize("page", ["README.md", "docs/beam-chain.md"])
def test_a_scoring_recipe_prints_the_figure_it_promises(page: str) -> None:
    code = recipe(ROOT / page)
    promised = re.search(r"print\(.*\)\s+# (J = .*)", code).group(1).strip()
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        exec(compile(code, page, "exec"), {})  # the page's own code, as a user pastes it
    assert out.getvalue().strip() == promised
