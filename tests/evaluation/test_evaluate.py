"""Baselines, the rollout path and the metric: J of the evaluator equals J of the simulator."""

from __future__ import annotations

import json

import numpy as np
import pytest

from jointgym.agents import ClippedLQRPolicy, ConstantPolicy, KLawPolicy, parse_policy
from jointgym.agents.specs import k_law_spec
from jointgym.dynamics import PAPER_PULSE, ActiveLaw, Pulse, simulate_two_beam
from jointgym.dynamics.paper_values import PAPER_ACTIVE_LAW, PAPER_K2
from jointgym.envs.task_env import make_env
from jointgym.evaluation.metrics import energy_fraction_integral
from jointgym.evaluation.rollout import rollout
from jointgym.evaluation.scenarios import Scenario, parse_scenario, standard_suite

PAPER = [Scenario("paper", PAPER_PULSE)]


def simulator_J(law: ActiveLaw, pulse: Pulse, solver_step: float, control_period: float) -> float:
    trajectory = simulate_two_beam(law, pulse, t_end=1.0, dt=solver_step, control_period=control_period)
    return float(energy_fraction_integral(trajectory.t, trajectory.energy[0], trajectory.energy_ref[0]))


@pytest.fixture(scope="module")
def env_timing() -> tuple[float, float]:
    env = make_env(1, {})
    timing = (env.dt / env.substeps, env.dt)
    env.close()
    return timing


@pytest.mark.parametrize(
    ("policy", "law"),
    [(KLawPolicy(0.0, 0.0, PAPER_K2), PAPER_ACTIVE_LAW), (ConstantPolicy(25.0), ActiveLaw(K0=25.0))],
    ids=["paper-law", "constant-25N"],
)
def test_evaluator_J_equals_simulator_J(policy, law, env_timing) -> None:
    solver_step, control_period = env_timing
    J_eval = rollout(policy, PAPER).metrics["J"][0]
    J_sim = simulator_J(law, PAPER_PULSE, solver_step, control_period)
    # the policy reads the state from the float32 observation: its force differs by ~1e-8 relative
    assert J_eval == pytest.approx(J_sim, rel=1e-6 if policy.law.K2 else 1e-10)


def test_clipped_lqr_beats_the_paper_law_on_the_paper_pulse() -> None:
    paper = rollout(parse_policy("paper"), PAPER).metrics["J"][0]
    lqr = rollout(ClippedLQRPolicy(), PAPER).metrics["J"][0]
    assert lqr < 0.9 * paper


def test_baselines_are_ordered_as_physics_says() -> None:
    """Free joint: no dissipation (zeta = 0), J = 1 after the pulse; any friction does better."""
    scenarios = parse_scenario("random:4", seed=3)
    zero = rollout(parse_policy("zero"), scenarios).metrics
    paper = rollout(parse_policy("paper"), scenarios).metrics
    np.testing.assert_allclose(zero["final_fraction"], 1.0, rtol=1e-9)
    assert np.all(paper["J"] < zero["J"])
    assert np.all(zero["peak_force"] == 0.0)


def test_passive_plant_runs_on_the_same_rollout_path() -> None:
    metrics = rollout(parse_policy("passive:k0=0,k1=200000,alpha=10"), PAPER).metrics
    zero = rollout(parse_policy("zero"), PAPER).metrics
    assert metrics["J"][0] < zero["J"][0]
    assert metrics["peak_force"][0] > 0.0


@pytest.mark.parametrize(
    "spec", ["paper", "zero", "constant:N=25", "k-law:K0=1,K1=2000,K2=5000", "clipped-lqr:R=0.01",
             "passive:k0=5,k1=200000,alpha=10"]
)
def test_policy_specs_parse(spec: str) -> None:
    assert hasattr(parse_policy(spec), "predict")


def test_k_law_spec_round_trips() -> None:
    spec = k_law_spec(1.5, 2500.0, 6100.0)
    law = parse_policy(spec).law
    assert (law.K0, law.K1, law.K2) == (1.5, 2500.0, 6100.0)
    assert k_law_spec(law.K0, law.K1, law.K2) == spec


@pytest.mark.parametrize(
    "spec",
    ["foo", "constant:N=abc", "k-law:K3=1", "paper:K2=1", "k-law:K2=-5", "clipped-lqr:R=0"],
)
def test_bad_policy_specs_raise_with_the_valid_forms(spec: str) -> None:
    with pytest.raises(ValueError) as error:
        parse_policy(spec)
    message = str(error.value)
    assert ("valid forms" in message) or ("must be" in message)


@pytest.mark.parametrize("spec", ["random:0", "random:x", "pulse:beam=3", "pulse:", "standard", "pulse:x=2"])
def test_bad_scenario_specs_raise(spec: str) -> None:
    with pytest.raises(ValueError, match="scenario|pulse|must be"):
        parse_scenario(spec)


def test_scenarios_are_seeded_and_the_suite_is_fixed() -> None:
    assert parse_scenario("random:5", seed=4) == parse_scenario("random:5", seed=4)
    assert parse_scenario("random:5", seed=4) != parse_scenario("random:5", seed=5)
    suite = standard_suite()
    assert suite == standard_suite()
    assert suite[0].pulse == PAPER_PULSE
    assert {s.pulse.beam for s in suite[1:]} == {1, 2}
    assert parse_scenario("pulse:beam=2,x=0.5,amp=10,dur=0.005")[0].pulse == Pulse(2, 0.5, 10.0, 0.005)


def test_a_several_joint_standard_suite_carries_the_reset_seed_that_defines_it() -> None:
    """The chain's standard suite is the episodes of ``reset(seed=STANDARD_SEED)``: a rollout
    without a seed takes that one (the same J as with it), another is refused, and one task's
    suite is the same on both chain tasks."""
    from jointgym.evaluation.scenarios import STANDARD_SEED, drawn_scenarios, reset_seed

    task = "jointgym/BeamChain-v0"
    suite = standard_suite(task=task)
    assert suite == standard_suite("jointgym/BeamChainField-v0")  # every chain task's: their own draws
    assert {s.seed for s in suite} == {STANDARD_SEED}
    assert standard_suite(task="jointgym/TwoBeamField-v0") == standard_suite()
    assert reset_seed(suite) == reset_seed(suite, STANDARD_SEED) == STANDARD_SEED
    assert reset_seed(drawn_scenarios(3)) == 0 and reset_seed(drawn_scenarios(3), 5) == 5
    with pytest.raises(ValueError, match=f"episodes of reset\\(seed={STANDARD_SEED}\\).*not 0"):
        rollout(parse_policy("paper", task), suite[:4], seed=0, task=task, only_J=True)
    with pytest.raises(ValueError, match="episodes of the resets \\[1, 2\\]"):
        reset_seed([*drawn_scenarios(1, "a", seed=1), *drawn_scenarios(1, "b", seed=2)])
    J = [rollout(parse_policy("paper", task), suite[:4], seed=seed, task=task, only_J=True).metrics["J"]
         for seed in (None, STANDARD_SEED)]
    assert np.array_equal(J[0], J[1]) and not np.allclose(J[0], rollout(
        parse_policy("paper", task), drawn_scenarios(4), seed=1, task=task, only_J=True).metrics["J"])


def test_state_feedback_policy_refuses_an_observation_it_cannot_read() -> None:
    env = make_env(2, {"obs": "sensors", "sensors": ("acc:1:0.25", "moment")})
    with pytest.raises(ValueError, match="theta, theta_dot missing from the task's observation"):
        KLawPolicy().bind(env)
    env.close()
    env = make_env(2, {"n_modes": 2})
    policy = KLawPolicy()
    policy.bind(make_env(2, {}))
    with pytest.raises(ValueError, match="observation has 8 entries"):
        policy.predict(env.reset(seed=0)[0])
    env.close()


def test_ppo_without_a_model_gives_a_clear_error(tmp_path) -> None:
    with pytest.raises(ValueError, match="no such file"):
        parse_policy(f"ppo:{tmp_path / 'missing'}")
    (tmp_path / "run").mkdir()
    (tmp_path / "run" / "weights.pt").write_bytes(b"not a zip")
    network = {"class": "MlpPolicy", "observation_shape": [4]}
    description = {"action": {"kind": "force"}, "env_id": "jointgym/TwoBeam-v0", "network": network}
    (tmp_path / "run" / "policy.json").write_text(json.dumps(description))
    with pytest.raises(ValueError, match="weights.pt: not a readable weights file"):
        parse_policy(f"ppo:{tmp_path / 'run'}")
    (tmp_path / "run" / "policy.json").write_text("{broken")
    with pytest.raises(ValueError, match="policy.json: corrupt"):
        parse_policy(f"ppo:{tmp_path / 'run'}")


def test_a_seeds_aggregate_interval_is_over_scenarios_not_pooled_episodes(tmp_path) -> None:
    """Five identical seeds of 25 scenarios: the interval of the aggregate is the one-seed interval
    (pooling 125 episodes as independent would make it about sqrt(5) narrower)."""
    from jointgym.evaluation.report import EvaluationWriter
    from jointgym.evaluation.rollout import METRICS, RolloutResult
    from jointgym.evaluation.scenarios import parse_scenario

    scenarios = parse_scenario("random:25", seed=0)
    J = np.random.default_rng(0).uniform(0.05, 0.3, 25)
    metrics = {m: np.full(25, 0.5) for m in METRICS}
    metrics["J"] = J
    writer = EvaluationWriter(tmp_path)
    names = [f"ppo:x#seed_{k}" for k in range(5)]
    for name in names:
        writer.add(name, scenarios, RolloutResult(dict(metrics), {}))
    writer.add_aggregate("ppo:x", names, {})
    one, pooled = writer.summary[names[0]]["J_ci95"], writer.summary["ppo:x"]["J_ci95"]
    np.testing.assert_allclose(pooled, one, rtol=1e-12)
    assert pooled[1] - pooled[0] > 0.03
