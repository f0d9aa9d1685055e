"""JointEnvConfig: every setting validated by name; arbitrary values give a one-line error or a
working, finite environment."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from jointgym.envs.config import JointEnvConfig, chain_config, sdof_config, two_beam_config
from jointgym.envs.two_beam import TwoBeamEnv

BAD = [
    ("N_max", 0.0),
    ("N_max", -1.0),
    ("N_max", math.inf),
    ("N_max", 1e7),
    ("dt", 0.0),
    ("dt", math.nan),
    ("dt", 2.0),
    ("substeps", 0),
    ("substeps", 2.5),
    ("substeps", 10**6),
    ("T", 0.0),
    ("T", 0.00015),
    ("T", 1e9),
    ("obs", "pixels"),
    ("obs_noise", -0.1),
    ("obs_noise", 1e300),
    ("obs_delay", -1),
    ("obs_delay", 2.0),
    ("obs_delay", 10**6),
    ("disturbance", "storm"),
    ("beams", ()),
    ("beams", (3,)),
    ("beams", (True,)),
    ("spans", (0,)),
    ("spans", (1, 3)),
    ("x_range", (0.5,)),
    ("x_range", (0.9, 0.1)),
    ("x_range", (-0.1, 0.5)),
    ("x_range", (0.0, 0.0)),
    ("x_range", (0.5, 1.0)),
    ("dur_range", (0.0, 0.0)),
    ("amp_range", (0.0, 1e300)),
    ("amp_range", (math.nan, 1.0)),
    ("dur_range", (-1.0, 0.01)),
    ("mu_range", (0.6, 0.4)),
    ("mu_range", (-0.1, 0.5)),
    ("actuator_tau", -1e-3),
    ("actuator_tau", math.inf),
    ("force_penalty", -1.0),
    ("model_modes", 0),
    ("model_modes", 2),
    ("sensors", ("theta",)),  # without obs="sensors"
    ("T", "1"),  # a number written as text, or a flag, is not a number
    ("T", True),
    ("dt", "0.001"),
    ("N_max", "500"),
    ("obs_noise", "0.02"),
    ("amp_range", ("1", "30")),
    # a drawn pulse within the limits of a given one (``Pulse``: 1e5 N, 10 s)
    ("amp_range", (5e5, 1e6)),
    ("dur_range", (500.0, 1000.0)),
]


@pytest.mark.parametrize(("name", "value"), BAD)
def test_each_bad_setting_is_refused_naming_it(name: str, value: object) -> None:
    with pytest.raises(ValueError, match=name if name != "sensors" else "obs='sensors'"):
        two_beam_config(**{name: value})


def test_settings_keep_their_keyword_names_and_sdof_defaults() -> None:
    config = two_beam_config(n_modes=2, zeta=0.01, N_max=300.0, T=0.5)
    assert (
        isinstance(config, JointEnvConfig) and config.params.n_modes == 2 and config.max_episode_steps == 500
    )
    assert config.replace(obs_noise=0.1).obs_noise == 0.1
    with pytest.raises(ValueError, match="obs_noise"):
        config.replace(obs_noise=-1.0)
    sdof = sdof_config(k=2000.0)
    assert sdof.N_max == 100.0 and sdof.plant_kind == "sdof" and sdof.params.k == 2000.0
    with pytest.raises(ValueError, match="beams"):
        sdof_config(beams=(1,))
    with pytest.raises(ValueError, match="spans"):
        sdof_config(spans=(1,))
    assert sdof.spans == (1,)  # the mass: what its pulses name
    # one setting on every structure: spans, which the two beams also take as beams
    assert two_beam_config(beams=(2,)) == two_beam_config(spans=(2,)) and two_beam_config().spans == (1, 2)
    with pytest.raises(ValueError, match="give spans or beams"):
        two_beam_config(beams=(2,), spans=(1,))
    with pytest.raises(ValueError, match="unknown settings"):
        two_beam_config(n_mode=2)
    # a misspelt setting is answered with the closest, the reward option's among them
    with pytest.raises(ValueError, match=r"\(did you mean reward\?\); allowed: params, .*, and the "
                       r"environment's reward, reference$"):
        two_beam_config(rewrd="difference")
    with pytest.raises(ValueError, match=r"\(reward and reference are the environment's options"):
        two_beam_config(reward="difference")  # the config itself takes none: gymnasium.make does
    with pytest.raises(ValueError, match=r"\(did you mean beams\?\)"):
        two_beam_config(beam=(1,))
    with pytest.raises(ValueError, match=r"\(did you mean n_modes\?\)"):
        chain_config(n_mode=2)
    with pytest.raises(ValueError, match=r"unknown settings \['spanz'\] \(got an unexpected keyword argument "
                       r"'spanz'\); allowed"):  # no hint at a setting the SDOF joint refuses
        sdof_config(spanz=(1,))


numbers = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True, width=64),
    st.integers(min_value=-10, max_value=10**6),
)
#: the environment's own settings (the plant's parameters are checked by TwoBeamParams' tests)
SETTINGS = ["N_max", "dt", "T", "obs_noise", "obs_delay", "actuator_tau", "force_penalty", "zeta", "n_modes"]


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(name=st.sampled_from(SETTINGS), value=numbers)
def test_arbitrary_values_give_a_named_error_or_a_finite_env(name: str, value: float) -> None:
    kwargs = {name: value}
    if name == "T":
        kwargs["dt"] = 1e-3
    try:
        env = TwoBeamEnv(**kwargs, **({} if name == "T" else {"T": 0.01}))
    except ValueError as error:
        message = str(error)
        assert "\n" not in message
        assert name in message or (name == "T" and "dt" in message), message
        return
    obs, info = env.reset(seed=0)
    for _ in range(3):  # at most the episode (T = 1e-3 s is one step)
        obs, reward, _, truncated, info = env.step(np.array([50.0], dtype=np.float32))
        if truncated:
            break
    assert np.all(np.isfinite(obs)) and math.isfinite(reward) and math.isfinite(info["J"])


def test_numpy_integers_are_whole_numbers_of_periods() -> None:
    assert two_beam_config(obs_delay=np.int64(2)).obs_delay == 2
    with pytest.raises(ValueError, match="obs_delay"):
        two_beam_config(obs_delay=np.float64(2.0))


@pytest.mark.parametrize("env_id", ["jointgym/TwoBeam-v0", "jointgym/BeamChain-v0"])
def test_a_batch_wider_than_its_limit_is_one_line_before_any_allocation(env_id: str) -> None:
    import gymnasium as gym

    from jointgym.envs.batch_base import MAX_NUM_ENVS

    with pytest.raises(ValueError, match=f"num_envs must be an integer >= 1 and <= {MAX_NUM_ENVS}"):
        gym.make_vec(env_id, num_envs=10**9, vectorization_mode="vector_entry_point")


@pytest.mark.parametrize(("env_id", "modes", "most"), [("jointgym/BeamChainField-v0", 16, 432),
                                                       ("jointgym/TwoBeam-v0", 32, 432)])
def test_many_modes_in_a_wide_batch_are_one_line_before_the_solver_is_built(env_id, modes, most) -> None:
    """A batch whose reset's matrix exponentials would take minutes and gigabytes is refused,
    naming the widest batch allowed; every registered task keeps ``MAX_NUM_ENVS``."""
    import gymnasium as gym

    from jointgym.envs.batch_base import MAX_BATCH_WORK, MAX_NUM_ENVS

    with pytest.raises(ValueError, match=f"num_envs x state size.3 must be at most .*use at most {most} env"):
        gym.make_vec(env_id, num_envs=4096, n_modes=modes, vectorization_mode="vector_entry_point")
    for task in ("jointgym/TwoBeamField-v0", "jointgym/BeamChainField-v0"):
        env = gym.make_vec(task, num_envs=1, vectorization_mode="vector_entry_point")
        assert MAX_NUM_ENVS * env.batch.state_size**3 <= MAX_BATCH_WORK


@pytest.mark.parametrize("env_id", ["jointgym/TwoBeam-v0", "jointgym/BeamChain-v0"])
def test_reset_options_that_are_not_a_dict_are_a_value_error(env_id: str) -> None:
    import gymnasium as gym

    for env in (gym.make(env_id), gym.make_vec(env_id, num_envs=2, vectorization_mode="vector_entry_point")):
        with pytest.raises(ValueError, match="options must be a dict"):
            env.reset(options=[1])


@pytest.mark.parametrize("vector", [False, True])
def test_a_refused_reset_draws_nothing_from_the_episodes(vector: bool) -> None:
    """A reset refused for its options (a pulse without energy, an unknown key, a bad mask, with
    or without a new seed) leaves the generator as it was: the next reset draws what it would
    have drawn."""
    import gymnasium as gym

    def make():
        if vector:
            return gym.make_vec("jointgym/TwoBeamField-v0", num_envs=3,
                                vectorization_mode="vector_entry_point")
        return gym.make("jointgym/TwoBeamField-v0")

    refused, untouched = make(), make()
    refused.reset(seed=7)
    untouched.reset(seed=7)
    for seed, options in ((None, {"pulse": {"beam": 1, "x": 0.3, "amp": 0.0, "dur": 0.01}}),
                          (None, {"nope": 1}), (9, {"reset_mask": np.ones(3)})):
        with pytest.raises(ValueError):
            refused.reset(seed=seed, options=options)
    np.testing.assert_array_equal(refused.reset()[0], untouched.reset()[0])


def test_the_T_limit_is_stated_in_seconds() -> None:
    with pytest.raises(ValueError, match=r"T must be at most 10000 s \(10000000 control periods"):
        two_beam_config(T=1e6)
