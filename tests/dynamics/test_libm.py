"""The elementary functions of ``jointgym.dynamics.libm`` are the C library's on every CPU, and
a task's numbers do not depend on which SIMD loops numpy picks."""

from __future__ import annotations

import math
import os
import subprocess
import sys

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from jointgym.dynamics import libm

FINITE = st.floats(-700.0, 700.0, allow_nan=False)
POSITIVE = st.floats(1e-300, 1e300, allow_nan=False)


@given(st.lists(FINITE, min_size=1, max_size=20))
def test_exp_is_the_c_library_s(values: list[float]) -> None:
    assert libm.exp(np.array(values)).tolist() == [math.exp(v) for v in values]


@given(st.lists(POSITIVE, min_size=1, max_size=20))
def test_logs_are_the_c_library_s(values: list[float]) -> None:
    assert libm.log(np.array(values)).tolist() == [math.log(v) for v in values]
    assert libm.log2(np.array(values)).tolist() == [math.log2(v) for v in values]


@given(st.floats(1e-3, 10.0), st.lists(st.floats(-30.0, 30.0), min_size=1, max_size=20))
def test_power_is_the_c_library_s_and_broadcasts(base: float, exponents: list[float]) -> None:
    assert libm.power(base, np.array(exponents)).tolist() == [math.pow(base, e) for e in exponents]


def test_the_edges_are_numpy_s() -> None:
    with np.errstate(all="ignore"):
        assert libm.exp(np.array([1000.0, -1000.0])).tolist() == [math.inf, 0.0]
        out = libm.log(np.array([0.0, -1.0]))
        assert out[0] == -math.inf and math.isnan(out[1])
        assert libm.power(np.array([0.0, -8.0]), np.array([-1.0, 0.5]))[0] == math.inf
    assert libm.exp(np.zeros((2, 3))).shape == (2, 3) and libm.exp(0.0).dtype == np.float64


_SCORE = """
import numpy as np
from jointgym.evaluation.rollout import rollout
from jointgym.evaluation.scenarios import parse_scenario
from jointgym.envs.tasks import task_kwargs
from jointgym.agents.learned import task_policy_spec
from jointgym.agents.specs import parse_policy
TASK = "jointgym/TwoBeamField-v0"
policy = parse_policy(task_policy_spec("cma-es", TASK))
J = rollout(policy, parse_scenario("random:16", 3), task_kwargs(TASK), seed=1,
             mu=np.linspace(0.35, 0.65, 16)).metrics["J"]
print(J.tobytes().hex())
"""


def _simd_features() -> list[str]:
    """numpy's dispatched SIMD targets this CPU runs beyond the baseline (AVX2, AVX-512)."""
    from numpy._core._multiarray_umath import __cpu_dispatch__, __cpu_features__

    return [name for name in __cpu_dispatch__ if __cpu_features__.get(name)]


@pytest.mark.skipif(sys.platform != "linux", reason="numpy's dispatch switch is read at import")
def test_a_task_s_numbers_do_not_depend_on_numpy_s_simd_loops() -> None:
    """The shipped gain policy on the Field task (a switching law: a last bit can change an
    episode) scored twice, with numpy's SIMD loops on and off: the same bits."""
    def score(disabled: list[str]) -> str:
        env = {**os.environ, "NPY_DISABLE_CPU_FEATURES": " ".join(disabled)}
        done = subprocess.run([sys.executable, "-c", _SCORE], capture_output=True, text=True, env=env,
                              check=True)
        return done.stdout.strip()

    assert score([]) == score(_simd_features())
