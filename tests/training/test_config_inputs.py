"""Hostile config files: YAML that expands past any config's size or nests without end, and
Python-literal keys holding operators, names or huge sizes, are refused with one line before
anything is built or echoed."""

from __future__ import annotations

import time
from pathlib import Path

import pytest

from jointgym.cli import main
from jointgym.dynamics.validation import quote
from jointgym.training.entries import ConfigError, load_yaml, python_literal


def alias_bomb(levels: int = 9) -> str:
    lines = ["l0: &l0 [x, x, x, x, x, x, x, x, x]"]
    for k in range(1, levels):
        lines.append(f"l{k}: &l{k} [{', '.join([f'*l{k - 1}'] * 9)}]")
    return "\n".join(lines) + "\n"


@pytest.mark.parametrize("option", ["--config", "--space"])
def test_a_yaml_of_nested_aliases_is_refused_fast_and_briefly(option: str, tmp_path: Path, capsys) -> None:
    path = tmp_path / "bomb.yml"
    path.write_text(alias_bomb())
    command = ["train", "--config", str(path)] if option == "--config" else [
        "sweep", "--space", str(path), "--trials", "1", "--out", str(tmp_path / "study")]
    started = time.perf_counter()
    assert main(command) == 2
    assert time.perf_counter() - started < 5.0
    err = capsys.readouterr().err
    assert "expands to more than" in err and len(err) < 400 and err.count("\n") == 1
    assert not (tmp_path / "study").exists()


def test_a_deeply_nested_yaml_is_one_line(tmp_path: Path, capsys) -> None:
    path = tmp_path / "deep.yml"
    path.write_text("a: " + "[" * 3000 + "]" * 3000 + "\n")
    assert main(["train", "--config", str(path)]) == 2
    err = capsys.readouterr().err
    assert "nested too deeply" in err and err.count("\n") == 1


def test_an_ordinary_config_with_an_alias_still_loads() -> None:
    data = load_yaml("a: &x {n_envs: 4}\nb: *x\n", "--config c.yml")
    assert data == {"a": {"n_envs": 4}, "b": {"n_envs": 4}}
    with pytest.raises(ConfigError, match="not valid YAML"):
        load_yaml("a: [1, 2", "--config c.yml")


@pytest.mark.parametrize(("text", "needle"), [
    ("dict(log_std_init=10**10**10)", "found BinOp"),
    ("dict(net_arch=[0]*10**9)", "found BinOp"),
    ("dict(net_arch=__import__('os'))", "found __import__"),
    ("dict(net_arch=list(range(10**9)))", "found list"),
    ("dict(x=" + "9" * 50 + ")", "integers are at most"),
    ("dict(x=[" + ", ".join(["1"] * 300) + "])", "at most 256 entries"),
    ("[" * 60 + "]" * 60, "nests deeper"),
    ("x" * 5000, "at most 2000"),
    ("dict(x=1e999)", "finite"),
    ("dict(**{'a': 1})", "found dict"),
])
def test_python_literal_keys_evaluate_nothing_and_bound_every_size(text: str, needle: str) -> None:
    started = time.perf_counter()
    with pytest.raises(ConfigError) as caught:
        python_literal("policy_kwargs", text)
    assert time.perf_counter() - started < 1.0
    message = str(caught.value)
    assert needle in message and len(message) < 300 and "'policy_kwargs'" in message


def test_python_literal_reads_what_the_zoo_writes() -> None:
    text = "dict(net_arch=dict(pi=[64, 64], vf=[64, 64]), log_std_init=-2.0, ortho_init=False)"
    assert python_literal("policy_kwargs", text) == {
        "net_arch": {"pi": [64, 64], "vf": [64, 64]}, "log_std_init": -2.0, "ortho_init": False}
    normalize = python_literal("normalize", "{'norm_obs': True, 'gamma': 0.99}")
    assert normalize == {"norm_obs": True, "gamma": 0.99}


def test_quote_cuts_any_value_without_building_its_repr() -> None:
    value: list = ["x"] * 9
    for _ in range(9):
        value = [value] * 9  # 9^10 leaves: its full repr would take gigabytes
    started = time.perf_counter()
    text = quote(value)
    assert time.perf_counter() - started < 0.1 and len(text) <= 80
    assert quote("k-law") == "'k-law'" and len(quote("y" * 10_000)) <= 80


@pytest.mark.parametrize("given", ["jointgym/training/configs/per-step.yml", "per-step", "per-step.yml",
                                   "configs/variants/residual.yml"])
def test_a_shipped_config_is_found_by_name_from_any_folder(given: str, tmp_path: Path, monkeypatch) -> None:
    from jointgym.training.entries import CONFIGS_DIR, shipped_config

    monkeypatch.chdir(tmp_path)
    found = shipped_config(Path(given))
    assert found.is_file() and found.parent in (CONFIGS_DIR, CONFIGS_DIR / "variants")
    assert found.name == Path(given).name if given.endswith(".yml") else found.name == f"{given}.yml"


def test_a_users_own_file_comes_before_a_shipped_one_of_the_same_name(tmp_path: Path, monkeypatch) -> None:
    from jointgym.training.entries import shipped_config

    monkeypatch.chdir(tmp_path)
    Path("ppo.yml").write_text("jointgym/TwoBeam-v0: {}\n")
    assert shipped_config(Path("ppo.yml")) == Path("ppo.yml")


def test_a_missing_config_names_the_shipped_ones(tmp_path: Path, monkeypatch, capsys) -> None:
    monkeypatch.chdir(tmp_path)
    assert main(["train", "--config", "nope.yml", "--env", "jointgym/TwoBeam-v0", "--out", "o"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "cannot read" in err and "per-step.yml" in err and "spaces/" not in err
    assert not (tmp_path / "o").exists()


def test_a_task_is_named_with_or_without_its_prefix() -> None:
    from jointgym.training.entries import config_entry

    data = {"jointgym/TwoBeam-v0": {"n_envs": 4}, "CartPole-v1": {}}
    assert config_entry(data, "TwoBeam-v0") == ("jointgym/TwoBeam-v0", {"n_envs": 4})
    assert config_entry(data, "CartPole-v1")[0] == "CartPole-v1"
    with pytest.raises(ConfigError, match="no entry 'Pendulum-v1'"):
        config_entry(data, "Pendulum-v1")
