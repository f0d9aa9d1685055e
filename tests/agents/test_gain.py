"""The CMA-ES gain policy: its law, its search, its files and its place beside PPO."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from jointgym.agents.gain import (
    K_REF,
    GainPolicy,
    gain_forces,
    initial_weights,
    law_weights,
    load_gain_policy,
    slip_rate_row,
)
from jointgym.agents.specs import parse_policy
from jointgym.agents.trained import SeedSet, load_policy
from jointgym.cli import main
from jointgym.envs.task_env import make_env
from jointgym.envs.tasks import task_kwargs
from jointgym.evaluation.rollout import rollout
from jointgym.evaluation.scenarios import parse_scenario
from jointgym.training.cma_es import load_es_config, parse_es_config, train_es, with_timesteps
from jointgym.training.ppo.config import ConfigError

FIELD = "jointgym/TwoBeamField-v0"
TINY = {"frames": 2, "population": 4, "episodes": 4, "sigma": 0.3, "generations": 3, "eval_every": 2}


def start_policy(task: str, frames: int = 2, filters: tuple[float, ...] = (), observer: bool = False,
                 **env_kwargs) -> GainPolicy:
    env = make_env(1, {**task_kwargs(task), **env_kwargs})
    row, names = slip_rate_row(env)
    states = env.nominal_model.system.size if observer else 0
    env.close()
    return GainPolicy(initial_weights(row, frames, len(filters), states), frames, names, {}, filters,
                      np.ones(states) if observer else None)


@pytest.mark.parametrize(("task", "filters", "observer"), [
    ("jointgym/TwoBeam-v0", (), False), ("jointgym/TwoBeamSensors-v0", (), False), (FIELD, (), False),
    (FIELD, (2.0, 30.0), False), (FIELD, (), True)])
def test_the_search_starts_at_the_k_law(task, filters, observer):
    """At its starting weights the gain policy is the K-law with K2 = K_REF on the task's own
    slip-rate reading (or state): the same J on every episode, with or without a filter bank or
    observer features."""
    scenarios = parse_scenario("random:6", 3)
    kwargs = task_kwargs(task)
    start = start_policy(task, filters=filters, observer=observer)
    gain = rollout(start, scenarios, kwargs, seed=5).metrics["J"]
    k_law = rollout(parse_policy(f"k-law:K2={K_REF}"), scenarios, kwargs, seed=5).metrics["J"]
    np.testing.assert_allclose(gain, k_law, rtol=1e-9)


def test_the_force_opposes_the_estimated_slip_and_stays_in_range():
    rng = np.random.default_rng(0)
    stack, weights = rng.normal(size=(200, 6)), rng.normal(size=12)
    force = gain_forces(stack, law_weights(weights, 1), np.array([50.0]), 300.0)[:, 0]
    assert force.min() >= 0.0 and force.max() <= 300.0
    moment, rate = stack @ weights[:6], stack @ weights[6:]
    wanted = np.clip(50.0 * moment * np.sign(rate), 0.0, 300.0)
    np.testing.assert_allclose(force, wanted)
    assert np.all(force[moment * rate < 0] == 0.0)
    # one row of weights per environment: a population in one batch
    per_env = np.repeat(weights[None], 200, axis=0)
    np.testing.assert_array_equal(gain_forces(stack, law_weights(per_env, 1), np.array([50.0]), 300.0)[:, 0],
                                  force)


def test_the_stack_restarts_with_the_episode():
    policy = start_policy(FIELD, frames=3)
    env = make_env(2, task_kwargs(FIELD))
    policy.bind(env)
    env.close()
    observation = np.ones((2, 5))
    _, state = policy.predict(observation, None, np.ones(2, bool))
    _, state = policy.predict(2 * observation, state, np.zeros(2, bool))
    assert state[:, 0, 0].tolist() == [2, 2] and state[:, 1, 0].tolist() == [1, 1]
    _, state = policy.predict(3 * observation, state, np.array([True, False]))
    assert state[0, :, 0].tolist() == [3, 0, 0] and state[1, :, 0].tolist() == [3, 2, 1]


def test_the_filter_bank_is_first_order_low_pass_from_the_episode_start():
    """A constant reading y from the first step gives ``(1 - a^t) y`` after t readings,
    ``a = exp(-1 / tau)``; a sinusoid well above ``1 / tau`` comes out a quarter period late (in
    phase with its integral) with the gain ``(1 - a) / (1 - a e^{-i w})``."""
    policy = start_policy(FIELD, frames=2, filters=(4.0, 50.0))
    env = make_env(2, task_kwargs(FIELD))
    policy.bind(env)
    env.close()
    keep = np.exp(-1.0 / np.array([4.0, 50.0]))
    state = None
    for t in range(1, 31):
        _, state = policy.predict(np.full((2, 5), 3.0), state, np.full(2, t == 1))
        np.testing.assert_allclose(state[:, 2:, 0], np.tile(3.0 * (1 - keep**t), (2, 1)), rtol=1e-12)
    _, state = policy.predict(np.full((2, 5), 1.0), state, np.array([True, False]))  # row 0 restarts
    np.testing.assert_allclose(state[0, 2:, 0], 1.0 - keep, rtol=1e-12)
    np.testing.assert_allclose(state[1, 2:, 0], keep * 3.0 * (1 - keep**30) + (1 - keep), rtol=1e-12)
    omega, state = 2 * np.pi / 40, None  # 40 control periods a cycle, tau = 50
    for t in range(2000):
        _, state = policy.predict(np.full((1, 5), np.sin(omega * t)), state, np.array([t == 0]))
    gain = (1 - keep[1]) / (1 - keep[1] * np.exp(-1j * omega))
    assert state[0, 3, 0] == pytest.approx(abs(gain) * np.sin(omega * 1999 + np.angle(gain)), abs=1e-9)
    assert abs(np.angle(gain) + np.pi / 2) < np.radians(15)  # nearly a quarter period late
    with pytest.raises(ValueError, match=r"at most 16 time constants in \[0.5, 100000\] control periods"):
        GainPolicy(policy.weights, 2, policy.readings, {}, (0.1,))
    with pytest.raises(ConfigError, match="config key 'filters' must be a list"):
        parse_es_config({FIELD: {"filters": [1, "x"]}})


def test_the_observer_features_estimate_the_plants_state_at_the_next_commands_period():
    """On Sensors (the nominal model is the plant) with nearly noise-free readings two periods late,
    the observer's features times their scales track the plant's modal state at the step the
    command acts on: 100-150 ms into the free decay of the joint (the policy's weights zero, so its
    commands, and the plant's force, are 0 N) the error is a few percent of the state's size
    (measured: 5 %, still falling), far below that of the filter's own estimate of the period
    the readings describe, which is two periods old (32 %)."""
    settings = {"obs_noise": 1e-4, "obs_delay": 2}
    policy = start_policy("jointgym/TwoBeamSensors-v0", frames=1, observer=True, **settings)
    env = make_env(4, {**task_kwargs("jointgym/TwoBeamSensors-v0"), **settings})
    policy.bind(env)
    assert policy.observer is not None and policy.observer.delay == env.config.obs_delay == 2
    policy.weights = np.zeros_like(policy.weights)
    observation, _ = env.reset(seed=0, options={"pulse": {"beam": 1, "x": 0.3, "amp": 40.0, "dur": 0.01}})
    state, ahead_error, late_error = None, [], []
    for step in range(150):
        action, state = policy.predict(observation, state)
        assert np.all(action == 0.0)
        if step >= 100:
            size = np.linalg.norm(env.state / env.obs_scale, axis=1)
            ahead = policy.observer_features(state[1]) * policy.observer_scale
            ahead_error.append(np.linalg.norm((ahead - env.state) / env.obs_scale, axis=1) / size)
            late_error.append(np.linalg.norm((state[1]["x"] - env.state) / env.obs_scale, axis=1) / size)
        observation, *_ = env.step(action)
    assert np.mean(ahead_error) < 0.1 and np.mean(ahead_error) < 0.3 * np.mean(late_error), (
        np.mean(ahead_error), np.mean(late_error))


def test_with_an_observer_a_partial_reset_restarts_only_that_environments_memory():
    """Environment 0 restarts at step 6 of a two-environment batch: from then on its forces are
    those of a fresh policy fed its readings from that step; environment 1 goes on as if alone."""
    policy = start_policy(FIELD, frames=3, observer=True)
    env = make_env(2, task_kwargs(FIELD))
    policy.bind(env)
    env.close()
    policy.weights = np.random.default_rng(1).normal(size=policy.weights.shape)
    readings = np.random.default_rng(2).normal(0.0, 0.3, size=(14, 2, 5))
    both, alone_0, alone_1 = None, None, None
    for t, observation in enumerate(readings):
        start = np.array([t == 0 or t == 6, t == 0])
        action, both = policy.predict(observation, both, start)
        if t >= 6:
            single_0, alone_0 = policy.predict(observation[:1], alone_0, np.array([t == 6]))
            np.testing.assert_array_equal(action[:1], single_0)
        single_1, alone_1 = policy.predict(observation[1:], alone_1, np.array([t == 0]))
        np.testing.assert_array_equal(action[1:], single_1)
    assert np.ptp(action) > 0


def test_observer_settings_that_do_not_fit_are_refused():
    with pytest.raises(ValueError, match=r"\(key 'observer'\) has 3 states; this task's nominal model has"):
        GainPolicy(np.zeros(2 * (2 * 5 + 3)), 2, start_policy(FIELD).readings, {}, (),
                   np.ones(3)).bind(make_env(1, task_kwargs(FIELD)))
    with pytest.raises(ValueError, match="observer_scale must be a list of positive numbers"):
        GainPolicy(np.zeros(2 * (2 * 5 + 3)), 2, start_policy(FIELD).readings, {}, (), np.array([1, 0, 1]))
    with pytest.raises(ConfigError, match="config key 'observer' must be one of kalman or null"):
        parse_es_config({FIELD: {"observer": "luenberger"}})
    with pytest.raises(ConfigError, match="config env_kwargs: a Kalman observer reads sensors"):
        parse_es_config({"jointgym/TwoBeam-v0": {"observer": "kalman"}})
    with pytest.raises(ConfigError, match="'observer' and 'common_noise' cannot be combined"):
        parse_es_config({FIELD: {"observer": "kalman", "common_noise": True}})


@pytest.fixture(scope="module")
def observer_run(tmp_path_factory):
    root = tmp_path_factory.mktemp("observer")
    (root / "tiny.yml").write_text(yaml.safe_dump({FIELD: {**TINY, "observer": "kalman"}}))
    assert main(["train", "--algo", "cma-es", "--config", str(root / "tiny.yml"), "--seed", "0",
                 "--out", str(root / "run"), "--no-progress"]) == 0
    return root / "run"


@pytest.mark.parametrize("observer", [
    [], "kalman", {"kind": "kalman"}, {"kind": "luenberger", "scale": [1.0] * 12},
    {"kind": "kalman", "scale": [1.0] * 12, "gain": 3}, {"kind": "kalman", "scale": []},
    {"kind": "kalman", "scale": [1.0] * 65}, {"kind": "kalman", "scale": [1.0] * 11 + [0.0]},
    {"kind": "kalman", "scale": [1.0] * 11 + [-2.0]}, {"kind": "kalman", "scale": [1.0] * 11 + [10**400]},
    {"kind": "kalman", "scale": [1.0] * 11 + [True]}, {"kind": "kalman", "scale": [1.0] * 11 + ["1"]},
    {"kind": ["kalman"], "scale": [1.0] * 12},
])
def test_a_bad_observer_in_a_policy_file_is_one_line_naming_it(observer_run, tmp_path, observer):
    meta = json.loads((observer_run / "policy.json").read_text())
    assert len(load_gain_policy(observer_run).observer_scale) == 12
    meta["observer"] = observer
    (tmp_path / "policy.json").write_text(json.dumps(meta))
    with pytest.raises(ValueError) as raised:
        load_gain_policy(tmp_path)
    assert len(str(raised.value).splitlines()) == 1 and "key 'observer'" in str(raised.value)


def test_a_huge_integer_in_a_policy_file_is_refused_by_name(observer_run, tmp_path):
    meta = json.loads((observer_run / "policy.json").read_text())
    meta["weights"][0] = 10**400
    (tmp_path / "policy.json").write_text(json.dumps(meta))
    with pytest.raises(ValueError, match="key 'weights' must be a list of 44 finite numbers"):
        load_gain_policy(tmp_path)
    meta["weights"][0] = 0.0
    meta["observer"]["scale"] = meta["observer"]["scale"][:11]
    meta["weights"] = meta["weights"][:42]
    (tmp_path / "policy.json").write_text(json.dumps(meta))
    policy = load_gain_policy(tmp_path)  # consistent on its own: the state count needs the task
    with pytest.raises(ValueError, match="key 'observer'"):
        policy.bind(make_env(1, task_kwargs(FIELD)))
    assert policy.gain is None and policy.observer is None  # left unbound


def test_a_run_with_an_observer_records_its_scales_and_reproduces_its_validation_j(observer_run):
    """The feature scales measured at the start are saved in ``policy.json`` and are what the
    measurement gives again; the policy loaded from the file scores the validation J the search
    recorded."""
    from jointgym.training.gain_task import observer_scale

    meta = json.loads((observer_run / "policy.json").read_text())
    assert meta["observer"]["kind"] == "kalman" and len(meta["observer"]["scale"]) == 12
    assert len(meta["weights"]) == 2 * (2 * 5 + 12)
    policy = load_policy(observer_run)
    J = rollout(policy, parse_scenario("random:16", 7), task_kwargs(FIELD)).metrics["J"].mean()
    assert J == pytest.approx(meta["validation_J"], rel=1e-12)
    scale = observer_scale(start_policy(FIELD, frames=2, observer=True), task_kwargs(FIELD))
    np.testing.assert_allclose(scale, meta["observer"]["scale"], rtol=1e-12)
    # each beam's first mode oscillates nearly freely: rms(q_dot) = omega rms(q), the estimate's too
    # (measured: 0.92 and 0.97 of omega; the higher modes' estimates carry more noise)
    env = make_env(1, task_kwargs(FIELD))
    A = env.nominal_model.system.A
    omega = np.sqrt(-np.diag(A[6:, :6]))
    for first in (0, 3):
        assert scale[6 + first] / scale[first] == pytest.approx(omega[first], rel=0.2)


def test_a_policy_for_other_readings_is_refused():
    policy = start_policy("jointgym/TwoBeam-v0", frames=1)
    with pytest.raises(ValueError, match="trained on the readings"):
        policy.bind(make_env(1, task_kwargs(FIELD)))
    with pytest.raises(ValueError, match="obs='full'"):
        slip_rate_row(make_env(1, {"obs": "normalized"}))


def test_a_short_search_learns_on_two_beam(tmp_path):
    """Ten generations move the gain well away from its K-law start, which is poor on the
    one-mode plant (K2 = 2000 against the paper's 6000): validation J falls by over a fifth."""
    config = parse_es_config({"jointgym/TwoBeam-v0": {**TINY, "frames": 1, "population": 8, "episodes": 8,
                                                       "generations": 10, "eval_every": 10}})
    meta = train_es(config, tmp_path / "run", progress_bar=False)
    start_J = np.loadtxt(tmp_path / "run" / "eval.csv", delimiter=",", skiprows=1, ndmin=2)[0, 1]
    assert meta["validation_J"] < 0.8 * start_J


@pytest.fixture(scope="module")
def seeds_run(tmp_path_factory):
    root = tmp_path_factory.mktemp("cma")
    (root / "tiny.yml").write_text(yaml.safe_dump({FIELD: TINY}))
    assert main(["train", "--algo", "cma-es", "--config", str(root / "tiny.yml"), "--seeds", "0,1",
                 "--out", str(root / "seeds"), "--no-progress"]) == 0
    assert main(["train", "--algo", "cma-es", "--config", str(root / "tiny.yml"), "--seed", "0",
                 "--out", str(root / "again"), "--no-progress"]) == 0
    return root


def test_seeds_give_runs_a_summary_and_reproducible_weights(seeds_run):
    summary = json.loads((seeds_run / "seeds" / "seeds.json").read_text())
    assert summary["seeds"] == [0, 1] and summary["algo"] == "cma-es" and summary["env_id"] == FIELD
    zero, one, again = (json.loads((seeds_run / f / "policy.json").read_text())
                        for f in ("seeds/seed_0", "seeds/seed_1", "again"))
    assert zero["weights"] == again["weights"]  # the same seed twice: the same policy
    assert zero["weights"] != one["weights"]
    for meta in (zero, one):
        assert meta["timesteps"] == 3 * 4 * 4 * 1000 and meta["generations"] == 3
        curve = np.loadtxt(seeds_run / "seeds" / f"seed_{meta['seed']}" / "eval.csv", delimiter=",",
                           skiprows=1, ndmin=2)
        assert meta["validation_J"] == curve[:, 1].min()
    assert (seeds_run / "seeds" / "seed_0" / "learning_curve.png").stat().st_size > 0


def test_the_evaluator_measures_the_validation_j_training_recorded(seeds_run):
    run = seeds_run / "seeds" / "seed_1"
    meta = json.loads((run / "policy.json").read_text())
    assert meta["validation_set"] == "random:16 seed 7"
    J = rollout(load_policy(run), parse_scenario("random:16", 7), task_kwargs(FIELD)).metrics["J"].mean()
    assert J == pytest.approx(meta["validation_J"], rel=1e-12)


def test_restarts_search_again_from_the_start_and_the_best_validated_mean_is_kept(tmp_path):
    """Two restarts of two generations: the means are validated at the start, at the end of
    each search and on ``eval_every``; the run keeps the best of them, on a validation set of
    ``validation_episodes`` episodes, which the evaluator reproduces."""
    config = parse_es_config({FIELD: {**TINY, "generations": 4, "restarts": 2, "eval_every": 3,
                                      "validation_episodes": 5}})
    seen: dict[int, float] = {}
    meta = train_es(config, tmp_path / "run", seed=4, progress_bar=False,
                    on_validation=lambda steps, J: seen.update({steps: J}) or True)
    per_generation = 4 * 4 * 1000
    assert list(seen) == [2 * per_generation, 3 * per_generation, 4 * per_generation]
    text = (tmp_path / "run" / "eval.csv").read_text()
    assert text.splitlines()[0] == "timesteps,validation_J,wall_s"
    curve = np.loadtxt(tmp_path / "run" / "eval.csv", delimiter=",", skiprows=1, ndmin=2)
    assert curve[:, 0].tolist() == [0, *seen] and meta["validation_J"] == curve[:, 1].min()
    walls = curve[:, 2]  # seconds, rounded to 0.1
    assert walls[0] == 0 and np.all(np.diff(walls) >= 0) and walls[-1] <= meta["wall_time_s"] + 0.05
    assert meta["validation_set"] == "random:5 seed 7" and meta["config"]["restarts"] == 2
    J = rollout(load_policy(tmp_path / "run"), parse_scenario("random:5", 7), task_kwargs(FIELD)).metrics["J"]
    assert J.mean() == pytest.approx(meta["validation_J"], rel=1e-12)
    # one search of four generations: the same as the first restart after two, not after four
    once: dict[int, float] = {}
    train_es(replace(config, restarts=1, eval_every=2), tmp_path / "one", seed=4, progress_bar=False,
             on_validation=lambda steps, J: once.update({steps: J}) or True)
    assert once[2 * per_generation] == seen[2 * per_generation]
    assert once[4 * per_generation] != seen[4 * per_generation]


def test_each_restart_is_a_new_search_from_the_k_law_start(monkeypatch, tmp_path):
    """Every restart builds a fresh CMA-ES at the starting weights with its own seed (the first
    with the run's seed); more restarts than generations is refused."""
    import cmaes

    made = []
    real = cmaes.CMA

    def recording(**kwargs):
        made.append(kwargs)
        return real(**kwargs)

    monkeypatch.setattr(cmaes, "CMA", recording)
    config = parse_es_config({FIELD: {**TINY, "generations": 3, "restarts": 3, "eval_every": 10}})
    train_es(config, tmp_path / "run", seed=5, progress_bar=False)
    start = start_policy(FIELD).weights
    assert len(made) == 3 and all(np.array_equal(m["mean"], start) for m in made)
    seeds = [m["seed"] for m in made]
    assert seeds[0] == 5 and len(set(seeds)) == 3
    with pytest.raises(ConfigError, match=r"'restarts' \(4\) must be at most 'generations' \(3\)"):
        parse_es_config({FIELD: {**TINY, "generations": 3, "restarts": 4}})
    with pytest.raises(ConfigError, match="fewer than the config's 3 restarts"):
        with_timesteps(config, 16_000)


def test_learned_loads_seeds_and_ppo_refuses_a_cma_es_run(seeds_run):
    folder = seeds_run / "seeds"
    loaded = parse_policy(f"learned:{folder}")
    assert isinstance(loaded, SeedSet) and loaded.seeds == (0, 1)
    assert all(isinstance(p, GainPolicy) for p in loaded.policies)
    for path in (folder, folder / "seed_0"):
        with pytest.raises(ValueError, match="a CMA-ES gain run, not a PPO one; pass learned:"):
            parse_policy(f"ppo:{path}")


def test_evaluating_a_seeds_folder_reports_seed_statistics(seeds_run, tmp_path):
    out = tmp_path / "eval"
    assert main(["evaluate", "--task", FIELD, "--policy", f"learned:{seeds_run / 'seeds'}", "--scenario",
                 "random:4", "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    entry = summary[f"learned:{seeds_run / 'seeds'}"]
    per_seed = list(entry["J_per_seed"].values())
    assert len(per_seed) == 2 and entry["J_iqm_ci95"][0] <= entry["J_iqm"] <= entry["J_iqm_ci95"][1]
    assert min(per_seed) <= entry["J_iqm"] <= max(per_seed)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(key=st.sampled_from(["algo", "readings", "frames", "filters", "observer", "weights"]),
       value=st.none() | st.booleans() | st.integers(-3, 100) | st.floats() | st.text(max_size=5)
       | st.lists(st.floats() | st.integers(-2, 2) | st.text(max_size=3), max_size=40))
def test_any_value_in_a_gain_policy_file_loads_or_is_one_line_naming_it(seeds_run, tmp_path, key, value):
    folder = tmp_path / "fuzz"
    folder.mkdir(exist_ok=True)
    meta = json.loads((seeds_run / "again" / "policy.json").read_text())
    meta[key] = value
    (folder / "policy.json").write_text(json.dumps(meta))
    try:
        policy = load_gain_policy(folder)
    except ValueError as error:
        assert len(str(error).splitlines()) == 1 and "policy.json" in str(error)
        assert f"'{key}'" in str(error) or "'weights'" in str(error), str(error)
    else:
        assert np.all(np.isfinite(policy.weights))


@pytest.mark.parametrize(("entry", "message"), [
    ({"frames": 0}, "'frames' must be in [1, 64]"),
    ({"sigma": float("nan")}, "'sigma' must be a finite number"),
    ({"population": 2.5}, "'population' must be an integer"),
    ({"lr": 1}, "'lr' is unknown; allowed: env_kwargs, common_noise, filters, observer, frames"),
    ({"population": 1024, "episodes": 1024}, "environments at once; at most"),
    ({"restarts": 0}, "'restarts' must be in [1, 100]"),
    ({"validation_episodes": 2000}, "'validation_episodes' must be in [1, 1024]"),
    ({"env_kwargs": [1]}, "'env_kwargs' must be a mapping"),
])
def test_a_bad_config_is_one_error_naming_the_key(entry, message):
    with pytest.raises(ConfigError) as raised:
        parse_es_config({FIELD: entry})
    assert message in str(raised.value)


def test_the_shipped_config_has_every_task():
    for task in ("jointgym/TwoBeam-v0", "jointgym/TwoBeamSensors-v0", FIELD):
        assert load_es_config(None, task).env_id == task


@pytest.mark.parametrize(("task", "env_kwargs", "message"), [
    (FIELD, {"dt": 0}, "dt"), (FIELD, {"T": -1}, "T"),
    ("jointgym/TwoBeam-v0", {"obs": "normalized"}, "obs='full'"),  # no slip rate to read
])
def test_env_kwargs_the_environment_refuses_are_one_config_error(task, env_kwargs, message):
    with pytest.raises(ConfigError, match="config env_kwargs: ") as raised:
        parse_es_config({task: {"env_kwargs": env_kwargs}})
    assert message in str(raised.value) and len(str(raised.value).splitlines()) == 1


def test_timesteps_become_whole_generations_recorded_in_the_run(tmp_path):
    (tmp_path / "tiny.yml").write_text(yaml.safe_dump({"jointgym/TwoBeam-v0": {**TINY, "frames": 1}}))
    assert main(["train", "--algo", "cma-es", "--config", str(tmp_path / "tiny.yml"), "--timesteps", "3.1e4",
                 "--out", str(tmp_path / "run"), "--no-progress"]) == 0  # 16000 steps a generation
    meta = json.loads((tmp_path / "run" / "policy.json").read_text())
    assert meta["generations"] == 2 and meta["timesteps"] == 32_000 and meta["config"]["generations"] == 2
    saved = yaml.safe_load((tmp_path / "run" / "config.yml").read_text())
    assert saved["jointgym/TwoBeam-v0"]["generations"] == 2
    code = main(["train", "--algo", "cma-es", "--config", str(tmp_path / "tiny.yml"), "--timesteps", "1e12",
                 "--out", str(tmp_path / "huge")])
    assert code == 2 and not (tmp_path / "huge").exists()


def test_a_generation_scores_each_candidate_on_the_same_episodes():
    """The population is scored in one batch, candidate-major: each candidate's cost is what its
    own rollout on the generation's episodes gives (a noise-free task with one friction
    coefficient, so the batch and the separate rollouts meet the same disturbances)."""
    from jointgym.training.gain_task import GainProblem, training_episodes

    config = parse_es_config({"jointgym/TwoBeam-v0": {**TINY, "frames": 1, "population": 4, "episodes": 3}})
    template = start_policy("jointgym/TwoBeam-v0", frames=1)
    candidates = template.weights + 0.3 * np.random.default_rng(1).normal(size=(4, template.weights.size))
    costs = GainProblem(config).costs(candidates, config.episodes, np.random.default_rng(9))
    scenarios, mu = training_episodes(config.episodes, np.random.default_rng(9), env_kwargs=config.env_kwargs)
    assert mu is None
    for candidate, cost in zip(candidates, costs, strict=True):
        own = GainPolicy(candidate, 1, template.readings, {})
        J = rollout(own, scenarios, config.env_kwargs).metrics["J"].mean()
        assert cost == pytest.approx(J, rel=1e-12)
    assert len(set(np.round(costs, 12))) == 4


def test_a_seed_out_of_the_searchs_range_is_refused(tmp_path, capsys):
    code = main(["train", "--algo", "cma-es", "--env", FIELD, "--seed", "-1", "--out", str(tmp_path / "r")])
    assert code == 2 and "--seed must be a whole number in [0, 4294967295]" in capsys.readouterr().err
    assert not (tmp_path / "r").exists()


@pytest.mark.parametrize("flag", [["--n-envs", "8"], ["--resume", "x"], ["--eval-freq", "10"],
                                  ["--checkpoint-freq", "10"], ["--torch-threads", "2"]])
def test_ppo_options_are_refused_for_cma_es(flag, tmp_path, capsys):
    code = main(["train", "--algo", "cma-es", "--env", FIELD, *flag, "--out", str(tmp_path / "r")])
    assert code == 2 and "is an option of --algo ppo" in capsys.readouterr().err
    assert not (tmp_path / "r").exists()


def test_a_cma_es_run_is_not_overwritten_without_force(seeds_run, capsys):
    kept = (seeds_run / "again" / "policy.json").read_text()
    code = main(["train", "--algo", "cma-es", "--config", str(seeds_run / "tiny.yml"),
                 "--out", str(seeds_run / "again")])
    err = capsys.readouterr().err
    assert code == 2 and "already holds a run (a cma-es run cannot be resumed)" in err
    assert "--resume" not in err
    assert (seeds_run / "again" / "policy.json").read_text() == kept


@settings(max_examples=10, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), size=st.floats(0.1, 30.0), observer=st.booleans())
def test_any_gain_policy_only_takes_energy_out(seed, size, observer):
    """Whatever its weights, once the pulse is over the gain policy's joint never adds energy to
    the field plant (five modes a beam, noisy late readings, actuator lag): a semi-active joint,
    with or without observer features."""
    rng = np.random.default_rng(seed)
    policy = start_policy(FIELD, frames=3, observer=observer)
    policy.weights = size * rng.normal(size=policy.weights.shape)
    env = make_env(4, task_kwargs(FIELD))
    policy.bind(env)
    pulse = {"beam": 1, "x": 0.3, "amp": 40.0, "dur": 0.01}
    observation, info = env.reset(seed=seed, options={"pulse": pulse})
    state, energy, forces = None, [], []
    for _ in range(120):
        action, state = policy.predict(observation, state)
        observation, _, _, _, info = env.step(action)
        energy.append(info["energy"])
        forces.append(action[:, 0])
    env.close()
    after_pulse = np.array(energy)[10:]
    assert np.all(np.diff(after_pulse, axis=0) <= 1e-12 * after_pulse[:-1])
    assert np.ptp(forces) > 0  # the law acted


def test_common_noise_gives_identical_candidates_identical_costs():
    """With ``common_noise`` every candidate's copy of an episode reads the same noise, so equal
    weights score equal costs; the environment's own noise, drawn per environment, does not."""
    from jointgym.training.gain_task import GainProblem

    entry = {**TINY, "population": 4, "episodes": 2}
    problem = GainProblem(parse_es_config({FIELD: entry}))
    same = np.repeat(problem.x0[None], 4, axis=0)
    shared = problem.costs(same, 2, np.random.default_rng(3), common_noise=True)
    assert np.ptp(shared) == 0.0
    own = problem.costs(same, 2, np.random.default_rng(3))
    assert np.ptp(own) > 0.0
    with pytest.raises(ConfigError, match="'common_noise' must be true or false"):
        parse_es_config({FIELD: {"common_noise": 1}})


def test_ctrl_c_saves_the_best_validated_mean_so_far(tmp_path, monkeypatch):
    """Ctrl-C in the middle of the third generation leaves a run that loads, marked interrupted,
    with the two whole generations and the best of the means validated before (the start and
    after each generation); the interrupt is raised again."""
    from jointgym.training.gain_task import GainProblem

    config = parse_es_config({FIELD: {**TINY, "generations": 6, "eval_every": 1}})
    scored = GainProblem.costs
    calls = []

    def interrupted_on_the_third(*args, **kwargs):
        calls.append(1)
        if len(calls) == 3:
            raise KeyboardInterrupt
        return scored(*args, **kwargs)

    monkeypatch.setattr(GainProblem, "costs", interrupted_on_the_third)
    with pytest.raises(KeyboardInterrupt):
        train_es(config, tmp_path / "run", seed=2, progress_bar=False)
    meta = json.loads((tmp_path / "run" / "policy.json").read_text())
    curve = np.loadtxt(tmp_path / "run" / "eval.csv", delimiter=",", skiprows=1, ndmin=2)
    assert meta["interrupted"] is True and meta["generations"] == 2 and meta["timesteps"] == 2 * 4 * 4 * 1000
    assert curve[:, 0].tolist() == [0, 16_000, 32_000] and meta["validation_J"] == min(curve[:, 1])
    validation = parse_scenario("random:16", 7)
    J = rollout(load_policy(tmp_path / "run"), validation, task_kwargs(FIELD)).metrics["J"]
    assert J.mean() == pytest.approx(meta["validation_J"], rel=1e-12)


def test_the_progress_line_ends_on_the_validation_j_the_run_reports(tmp_path, capsys):
    """The progress bar's "best validation" after the last generation is the figure the run saves
    and the command prints (the last validation comes before the line is drawn)."""
    import re

    config = parse_es_config({FIELD: {**TINY, "generations": 3, "eval_every": 2, "validation_episodes": 3}})
    meta = train_es(config, tmp_path / "run", seed=2, progress_bar=True)
    shown = re.findall(r"best validation ([0-9.]+)", capsys.readouterr().err)
    assert shown and float(shown[-1]) == pytest.approx(meta["validation_J"], abs=5e-5)
