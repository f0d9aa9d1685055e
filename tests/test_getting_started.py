"""The first example a user copies learns: the Python block of ``docs/getting-started.md`` runs as
written and its learned policy beats the K-law it starts from, by the figures the page prints."""

from __future__ import annotations

import contextlib
import io
import re
from pathlib import Path

PAGE = Path(__file__).resolve().parents[1] / "docs" / "getting-started.md"


def test_the_getting_started_example_learns_and_prints_what_the_page_says(tmp_path) -> None:
    text = PAGE.read_text()
    code = re.search(r"```python\n(.*?)```", text, re.S).group(1)
    assert "reward=\"difference\"" in code and ".learn(" in code
    printed = io.StringIO()
    namespace = {"__name__": "getting_started"}
    with contextlib.redirect_stdout(printed):
        exec(compile(code, str(PAGE), "exec"), namespace)  # noqa: S102 - our own page
    values = {name: float(J) for name, J in re.findall(r"^(K-law \(the start\)|learned):\s+J = ([0-9.]+)$",
                                                       printed.getvalue(), re.M)}
    assert values["learned"] < 0.9 * values["K-law (the start)"], printed.getvalue()
    shown = re.search(r"```text\n(.*?)```", text, re.S).group(1)
    assert shown.strip() == printed.getvalue().strip()  # the page shows what the example prints

    # the page's command scores the saved model through sb3: with its action map: the same J
    from jointgym.agents.specs import parse_policy
    from jointgym.evaluation.rollout import rollout
    from jointgym.evaluation.scenarios import parse_scenario

    spec = re.search(r"--policy (sb3:model\.zip,action=\S+)", text).group(1)
    namespace["model"].save(tmp_path / "model.zip")
    policy = parse_policy(spec.replace("model.zip", str(tmp_path / "model.zip")), "jointgym/TwoBeam-v0")
    J = rollout(policy, parse_scenario("paper"), {}, task="jointgym/TwoBeam-v0").metrics["J"][0]
    assert abs(J - values["learned"]) < 5e-5  # the page prints 4 digits
