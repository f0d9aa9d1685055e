"""The CLIs under careless or hostile use: strict JSON, no rerun deleting results, no
write through a planted symlink, one-line errors for bad numbers, and spec parsers that never
let a NaN or a traceback through."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from jointgym import cli, jsonio
from jointgym.jsonio import loads_strict


def run_cli(argv: list[str], capsys) -> tuple[int, str, str]:
    try:
        code = cli.main(argv)
    except SystemExit as exit_:  # argparse errors exit from inside parse_args
        code = exit_.code
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def assert_one_line_error(code: int, err: str, needle: str = "") -> None:
    assert code == 2, err
    err = err.rsplit("\r", 1)[-1]  # after what a progress bar drew and erased
    assert err.count("\n") == 1 and err.startswith("jointgym") and "Traceback" not in err, err
    assert needle in err, err


SIMULATE_FAST = ["simulate", "--t-end", "0.05", "--dt", "0.001"]


# -- 1. one strict JSON writer ---------------------------------------------------------------------

def test_jsonio_writes_null_for_missing_numbers_and_plain_types() -> None:
    value = {"nan": float("nan"), "inf": np.float64("inf"), "ninf": -math.inf, "int": np.int64(3),
             "bool": np.bool_(True), "array": np.array([1.0, np.nan]), "tuple": (1, 2.5), 7: None}
    text = jsonio.dumps(value)
    assert loads_strict(text) == {"nan": None, "inf": None, "ninf": None, "int": 3, "bool": True,
                                  "array": [1.0, None], "tuple": [1, 2.5], "7": None}
    with pytest.raises(TypeError, match="no JSON form for a set"):
        jsonio.dumps({"set": {1, 2}})
    assert loads_strict(jsonio.dumps({"path": Path("/x")})) == {"path": "/x"}  # run folders in metadata
    with pytest.raises(ValueError, match="not JSON: NaN"):
        loads_strict('{"J": NaN}')


def strict_json_files(folder: Path) -> dict[str, object]:
    """Every *.json in ``folder`` parsed with the strict parser (raises on NaN/Infinity)."""
    files = sorted(folder.glob("*.json"))
    assert files, f"no JSON file in {folder}"
    return {path.name: loads_strict(path.read_text()) for path in files}


def test_simulate_summary_is_strict_json_with_null_for_never(tmp_path, capsys) -> None:
    # the free joint never reaches 1 % and is not stuck at the end: t_1pct and final_stick_time
    # have no value (they were NaN in summary.json before)
    out = tmp_path / "free"
    code, _, err = run_cli([*SIMULATE_FAST, "--law", "none", "--out", str(out)], capsys)
    assert code == 0, err
    summary = strict_json_files(out)["summary.json"]
    assert summary["t_1pct"] is None and summary["final_stick_time"] is None
    assert math.isfinite(summary["J"]) and summary["J"] > 0.5


def test_evaluate_and_benchmark_json_is_strict(tmp_path, capsys) -> None:
    out = tmp_path / "eval"
    code, _, err = run_cli(["evaluate", "--policy", "zero", "--policy", "paper", "--scenario", "paper",
                            "--out", str(out)], capsys)
    assert code == 0, err
    summary = strict_json_files(out)["summary.json"]
    assert summary["zero"]["t_1pct_mean"] is None  # the free joint never gets to 1 %
    bench = tmp_path / "bench"
    code, _, err = run_cli(["benchmark", "--no-learned", "--tune-evaluations", "3", "--out", str(bench),
                            "--no-progress"], capsys)
    assert code == 0 and "\r" not in err, err  # no bar's frames: a log holds the messages alone
    files = strict_json_files(bench)
    assert set(files) == {"summary.json", "tuning.json"}
    assert math.isfinite(files["tuning.json"]["k_law"]["J"])


# -- 2. the parser: no silent skip, light imports ---------------------------------------------------

def test_a_subcommand_that_fails_to_import_is_not_skipped(monkeypatch, capsys) -> None:
    monkeypatch.setitem(cli.COMMANDS, "broken", "jointgym.commands.no_such_module")
    with pytest.raises(cli.SubcommandImportError, match="subcommand broken"):
        cli.build_parser()
    assert cli.main(["simulate", "-h"]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "jointgym.commands.no_such_module" in err


def test_help_imports_no_heavy_library() -> None:
    code = ("import sys; from jointgym.cli import build_parser; build_parser(); "
            "print(sorted({m.split('.')[0] for m in sys.modules} & "
            "{'matplotlib', 'scipy', 'torch', 'stable_baselines3', 'tqdm', 'pandas'}))")
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert result.stdout.strip() == "[]"
    loaded = ("import sys; from jointgym.cli import build_parser; build_parser(); "
              "print('jointgym.dynamics.core' in sys.modules, 'jointgym.dynamics._kernel' in sys.modules)")
    result = subprocess.run([sys.executable, "-c", loaded], capture_output=True, text=True, check=True)
    assert result.stdout.strip() == "False False"


# -- 3. no rerun deletes results, no write through a symlink ----------------------------------------

def test_rerun_of_every_command_into_a_folder_holding_results_is_refused(tmp_path, capsys) -> None:
    out = tmp_path / "results"
    out.mkdir()
    (out / "episodes.csv").write_text("policy,scenario\nkept,15000 rows\n")
    (out / "summary.json").write_text("{}")
    before = {p.name: p.read_text() for p in out.iterdir()}
    for argv in (
        ["evaluate", "--policy", "zero", "--scenario", "paper"],
        [*SIMULATE_FAST],
        ["paper", "--fast", "--quiet"],
        ["benchmark", "--no-learned"],
    ):
        code, _, err = run_cli([*argv, "--out", str(out)], capsys)
        assert_one_line_error(code, err, "--force")
        assert {p.name: p.read_text() for p in out.iterdir()} == before, argv


@pytest.mark.parametrize(("argv", "needle"), [
    (["evaluate", "--policy", "zero", "--episodes", "1000000000000", "--scenario", "random"], "episodes"),
    (["evaluate", "--policy", "zero", "--scenario", "random:-3"], "random:-3"),
    ([*SIMULATE_FAST, "--mu", "-1"], "mu must be >= 0"),
    (["benchmark", "--modes", "0"], "modes"),
])
def test_a_bad_argument_is_named_before_the_folder_holding_results(argv, needle, tmp_path, capsys) -> None:
    """The error a user can fix in the command comes first: a bad number is named even when
    ``--out`` also holds results (which would be refused next)."""
    out = tmp_path / "results"
    out.mkdir()
    (out / "summary.json").write_text("{}")
    code, _, err = run_cli([*argv, "--out", str(out)], capsys)
    assert_one_line_error(code, err, needle)
    assert "already holds results" not in err


def test_evaluate_rerun_keeps_the_interrupted_rows(tmp_path, capsys) -> None:
    out = tmp_path / "eval"
    argv = ["evaluate", "--policy", "zero", "--scenario", "paper", "--out", str(out)]
    assert run_cli(argv, capsys)[0] == 0
    rows = (out / "episodes.csv").read_text()
    code, _, err = run_cli(argv, capsys)
    assert_one_line_error(code, err, "already holds results")
    assert (out / "episodes.csv").read_text() == rows


@pytest.mark.parametrize("command, outputs", [
    (SIMULATE_FAST, ("trajectory.csv", "summary.json", "response.png")),
    (["evaluate", "--policy", "zero", "--scenario", "paper"],
     ("episodes.csv", "summary.json", "summary.md", "J_per_policy.png")),
])
def test_a_planted_symlink_is_replaced_not_followed(command, outputs, tmp_path, capsys) -> None:
    out = tmp_path / "out"
    out.mkdir()
    victims = {}
    for name in outputs:
        victim = tmp_path / f"victim-{name}"
        victim.write_text("precious")
        (out / name).symlink_to(victim)
        victims[name] = victim
    code, _, err = run_cli([*command, "--out", str(out), "--force"], capsys)
    assert code == 0, err
    for name, victim in victims.items():
        assert victim.read_text() == "precious", name
        assert not (out / name).is_symlink() and (out / name).stat().st_size > 0, name


def test_a_planted_link_to_a_folder_is_replaced_by_a_subfolder(tmp_path) -> None:
    from jointgym.commands.common import CLIError, prepare_out_dir

    out, elsewhere = tmp_path / "out", tmp_path / "elsewhere"
    out.mkdir()
    elsewhere.mkdir()
    (out / "TwoBeam-v0").symlink_to(elsewhere, target_is_directory=True)
    with pytest.raises(CLIError, match="is a symbolic link; pass --force"):
        prepare_out_dir(out / "TwoBeam-v0", inside=True)
    sub = prepare_out_dir(out / "TwoBeam-v0", force=True, inside=True)
    assert sub.is_dir() and not sub.is_symlink() and elsewhere.is_dir()


def test_a_write_that_fails_midway_is_one_line(monkeypatch, tmp_path, capsys) -> None:
    import errno

    from jointgym import outfiles

    def full(*args, **kwargs):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(tmp_path / "run" / "summary.json"))

    monkeypatch.setattr(outfiles, "write_text", full)
    code, _, err = run_cli([*SIMULATE_FAST, "--out", str(tmp_path / "run")], capsys)
    assert_one_line_error(code, err, "summary.json: No space left on device")


def test_running_out_of_memory_is_one_line(monkeypatch, tmp_path, capsys) -> None:
    from jointgym.dynamics import simulate

    def no_memory(*args, **kwargs):
        raise MemoryError

    monkeypatch.setattr(simulate, "simulate_two_beam", no_memory)
    code, _, err = run_cli([*SIMULATE_FAST, "--out", str(tmp_path / "run")], capsys)
    assert_one_line_error(code, err, "not enough memory for this run")
    assert not (tmp_path / "run").exists()


def test_an_evaluation_too_wide_for_its_modes_is_refused_before_its_pulses_are_checked(tmp_path, capsys):
    argv = ["evaluate", "--policy", "paper", "--modes", "32", "--episodes", "2000",
            "--out", str(tmp_path / "e")]
    code, _, err = run_cli(argv, capsys)
    assert_one_line_error(code, err, "use at most 432 environments, or fewer modes")


@pytest.mark.parametrize(("options", "needle"), [
    (["--exact", "--modes", "9"], "at most 32 state entries"),
    (["--exact", "--t-end", "30"], "must be at most 20 s long"),
])
def test_an_event_driven_run_beyond_its_bounds_is_one_line(options, needle, tmp_path, capsys) -> None:
    code, _, err = run_cli(["simulate", *options, "--out", str(tmp_path / "run")], capsys)
    assert_one_line_error(code, err, needle)


def test_too_long_and_unwritable_out_are_one_line(tmp_path, capsys) -> None:
    too_long = tmp_path / ("x" * 300)
    code, _, err = run_cli([*SIMULATE_FAST, "--out", str(too_long / "run")], capsys)
    assert_one_line_error(code, err, "--out")
    if os.geteuid() == 0:  # root writes into a read-only mode folder; /sys refuses everyone
        unwritable = Path("/sys/jointgym-test-out")
        if not Path("/sys").is_dir():
            pytest.skip("no read-only location for root")
    else:
        locked = tmp_path / "locked"
        locked.mkdir()
        locked.chmod(0o555)
        unwritable = locked / "run"
    code, _, err = run_cli([*SIMULATE_FAST, "--out", str(unwritable)], capsys)
    assert_one_line_error(code, err, "cannot write there")


# -- 4. numbers that are not numbers ----------------------------------------------------------------

@pytest.mark.parametrize("options, needle", [
    (["--pulse", "x=0"], "no energy"),
    (["--pulse", "x=1e-300"], "no energy"),
    (["--pulse", "dur=0"], "dur must be > 0"),
    (["--pulse", "amp=1e300"], "amp must be in"),
    (["--pulse", "amp=-inf"], "amp must be in"),
    (["--pulse", "dur=1e9"], "dur must be in"),
    (["--pulse", "dur=0.0900316"], "the floor is 5 %"),  # beam 1's period: E_ref ~ 0
    (["--pulse", "beam=2,x=0.5,dur=0.2917025"], "the floor is 5 %"),  # beam 2's period
    (["--pulse", "amp=0", "--x0", "1e160,0,0,0"], "x0 must have every entry in"),
    (["--modes", "1000"], "n_modes must be in [1, 32]"),
    (["--t-end", "1e300"], "t_end / dt must be at most"),
    (["--dt", "1e-300"], "t_end / dt must be at most"),
    (["--K2", "1e300"], "K2 must be in"),
    (["--mu", "1e300"], "mu must be in"),
    (["--kr", "1e300"], "k_r must be in"),
    (["--law", "passive", "--k1", "1e300"], "k1 must be in"),
    (["--law", "constant", "--normal-force", "1e300"], "normal-force must be in"),
])
def test_simulate_refuses_numbers_that_become_nan(options, needle, tmp_path, capsys) -> None:
    out = tmp_path / "never"
    code, _, err = run_cli([*SIMULATE_FAST, *options, "--out", str(out)], capsys)
    assert_one_line_error(code, err, needle)
    assert not out.exists()


def test_physical_parameters_are_range_checked_at_once() -> None:
    import time

    from jointgym.dynamics.params import SDOFParams, TwoBeamParams

    for name, value in (("EI1", 1e300), ("EI2", 1e-300), ("m1", 1e300), ("L2", 1e-300), ("r", 5.0)):
        with pytest.raises(ValueError, match=rf"^{name} must be in \["):
            TwoBeamParams(**{name: value})
    for name, value in (("k", 1e300), ("m", 1e-300), ("c", 1e300), ("mu", 1e300)):
        with pytest.raises(ValueError, match=rf"^{name} must be in \["):
            SDOFParams(**{name: value})
    start = time.perf_counter()
    with pytest.raises(ValueError, match="n_modes"):
        TwoBeamParams(n_modes=1000)
    assert time.perf_counter() - start < 2.0  # milliseconds when idle; minutes before


@pytest.mark.parametrize("task, pulse", [
    ("jointgym/TwoBeam-v0", "pulse:beam=1,x=0.25,amp=25,dur=0.0900316"),  # beam 1's period
    ("jointgym/BeamChain-v0", "pulse:beam=1,x=0.25,amp=25,dur=0.0900316"),  # span 1's, as L1
    ("jointgym/BeamChainField-v0", "pulse:beam=3,x=0.25,amp=25,dur=0.0900316"),  # span 3 is an L1
])
def test_evaluate_and_tune_law_refuse_a_pulse_without_energy(task, pulse, tmp_path, capsys) -> None:
    """On every task a given pulse that leaves no energy for J is refused by its name, on the
    task's own free structure, before anything is written."""
    for argv in (["evaluate", "--policy", "zero", "--out", str(tmp_path / "e")], ["tune-law"]):
        code, _, err = run_cli([*argv, "--task", task, "--scenario", pulse], capsys)
        assert_one_line_error(code, err, f"scenario {pulse}: the scenario leaves E_ref = ")
    assert not (tmp_path / "e").exists()


def test_tune_law_prints_no_spec_after_a_nan(monkeypatch, capsys) -> None:
    from jointgym.evaluation import tuning

    def diverged(*args, **kwargs):
        return tuning.TunedLaw(0.0, 0.0, 6000.0, float("nan"), 3, float("nan"))

    monkeypatch.setattr(tuning, "tune_k_law", diverged)
    code, out, err = run_cli(["tune-law", "--scenario", "paper", "--max-evaluations", "3"], capsys)
    assert_one_line_error(code, err, "not finite")
    assert "policy spec" not in out


def test_evaluate_fails_on_a_non_finite_metric_before_writing_its_rows(monkeypatch, tmp_path, capsys) -> None:
    from jointgym.evaluation import evaluate, rollout

    real = rollout.rollout

    def poisoned(policy, scenarios, *args, **kwargs):
        result = real(policy, scenarios, *args, **kwargs)
        if kwargs.get("steps", None) != 0:
            result.metrics["J"] = np.full(len(scenarios), np.nan)
        return result

    monkeypatch.setattr(evaluate, "rollout", poisoned)
    out = tmp_path / "eval"
    code, _, err = run_cli(["evaluate", "--policy", "zero", "--scenario", "paper", "--out", str(out)], capsys)
    assert_one_line_error(code, err, "J is not finite")
    assert (out / "episodes.csv").read_text().count("\n") == 1  # the header only


def test_simulate_fails_on_a_diverged_run_and_writes_nothing(monkeypatch, tmp_path, capsys) -> None:
    from jointgym.dynamics import simulate

    real = simulate.simulate_two_beam

    def diverged(*args, **kwargs):
        trajectory = real(*args, **kwargs)
        trajectory.energy[0, -1] = np.inf
        return trajectory

    monkeypatch.setattr(simulate, "simulate_two_beam", diverged)
    out = tmp_path / "never"
    code, _, err = run_cli([*SIMULATE_FAST, "--out", str(out)], capsys)
    assert_one_line_error(code, err, "energy is not finite")
    assert not out.exists()


# -- 5. spec parsing ------------------------------------------------------------------------------

@pytest.mark.parametrize("spec, needle", [
    ("k-law:K2=1,K2=7000", "K2 is given twice"),
    ("k-law:", "nothing after the colon"),
    ("k-law:K0=1,,K2=3", "an empty item"),
    ("paper:", "nothing after the colon"),
    ("ppo:", "nothing after the colon"),
    ("zero:N=3", "takes no arguments"),
    ("constant:N=1e300", "N must be in"),
    ("constant:N=nan", "N must be"),
    ("clipped-lqr:R=1e308", "R must be in [1e-10, 1e+10]"),
    ("clipped-lqr:R=1e-300", "R must be in"),
    ("passive:alpha=90", "alpha must be in [0, 90)"),
    ("passive:k0=1,k0=2", "k0 is given twice"),
    ("k-law:K1=0x10", "K1 must be a number"),
])
def test_policy_spec_errors_name_the_parameter(spec, needle, tmp_path, capsys) -> None:
    out = tmp_path / "x"
    code, _, err = run_cli(["evaluate", "--policy", spec, "--scenario", "paper", "--out", str(out)], capsys)
    assert_one_line_error(code, err, needle)


@pytest.mark.parametrize(("flags", "message"), [
    (["--timesteps", "1e30"], "--timesteps must be in [1, 1e+10]"),
    (["--timesteps", "1e13"], "--timesteps must be in [1, 1e+10]"),
    (["--n-envs", "100000"], "--n-envs must be in [1, 16384]"),
    (["--torch-threads", "100000"], "--torch-threads must be a whole number in [1, 64]"),
    (["--seed", "-1"], "--seed must be a whole number in [0, 4294967295], got -1"),
    (["--seeds", "0,4294967296"], "--seed must be a whole number in [0, 4294967295], got 4294967296"),
    # each process holds its own run (about half a GB): no more at once than the machine's cores
    (["--seeds", "0,1,2", "--jobs", str((os.cpu_count() or 1) + 1)], "--jobs must be in 1.."),
    (["--algo", "cma-es", "--env", "jointgym/TwoBeam-v0", "--seeds", "0,1,2", "--jobs",
      str((os.cpu_count() or 1) + 1)], "--jobs must be in 1.."),
])
def test_train_overrides_pass_the_checks_of_the_config_keys_they_override(flags, message, tmp_path, capsys):
    """A command-line override is checked as the config key it overrides, before anything is
    written: a budget beyond what a user can wait for is refused, not trained without end."""
    from jointgym.cli import main

    code = main(["train", *flags, "--out", str(tmp_path / "run"), "--no-progress"])
    err = capsys.readouterr().err.strip()
    assert code == 2 and message in err and len(err.splitlines()) == 1
    assert not (tmp_path / "run").exists()


@pytest.mark.parametrize("force", ["600", "1e6"])
def test_a_constant_force_above_n_max_is_refused_not_clipped(force, tmp_path, capsys):
    """``constant:N`` above the task's 500 N would be clipped while the table named the asked-for
    force: it is refused by name before anything is written, as ``N=-1`` is."""
    code = cli.main(["evaluate", "--policy", f"constant:N={force}", "--scenario", "paper",
                     "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err.strip()
    assert code == 2 and "allowed 0 <= N <= N_max = 500 N" in err and len(err.splitlines()) == 1
    assert not (tmp_path / "out").exists()
    assert cli.main(["evaluate", "--policy", "constant:N=500", "--scenario", "paper",
                     "--out", str(tmp_path / "ok")]) == 0


def test_commands_run_blas_on_one_thread_and_restore_it(monkeypatch, tmp_path) -> None:
    """Every command runs numpy's BLAS on one thread, in its process and (through the environment)
    in the processes it starts, and leaves the caller's setting as it was."""
    import contextlib
    import os

    from threadpoolctl import threadpool_info, threadpool_limits

    import jointgym.cli as cli

    def blas_threads() -> set[int]:
        return {info["num_threads"] for info in threadpool_info() if info["user_api"] == "blas"}

    monkeypatch.delenv("OPENBLAS_NUM_THREADS", raising=False)
    with threadpool_limits(limits=2, user_api="blas"):  # a caller with two BLAS threads
        with cli.one_blas_thread():
            assert blas_threads() == {1} and os.environ["OPENBLAS_NUM_THREADS"] == "1"
        assert blas_threads() == {2} and "OPENBLAS_NUM_THREADS" not in os.environ
    seen = []

    @contextlib.contextmanager
    def recorded():
        seen.append("entered")
        yield

    monkeypatch.setattr(cli, "one_blas_thread", recorded)
    assert cli.main(["evaluate", "--policy", "paper", "--episodes", "1", "--out", str(tmp_path / "o")]) == 0
    assert seen == ["entered"]


@pytest.mark.parametrize("command", [["evaluate", "--policy", "paper"], ["simulate"], ["paper"], ["train"],
                                     ["benchmark"], ["sweep", "--trials", "1"]])
def test_an_empty_out_is_refused_by_every_command(command, tmp_path, capsys, monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)
    with pytest.raises(SystemExit) as caught:
        cli.main([*command, "--out", ""])
    assert caught.value.code == 2
    err = capsys.readouterr().err
    assert "--out: must name a folder" in err and err.count("\n") == 1
    assert not any(tmp_path.iterdir())


def test_sweep_takes_the_timesteps_train_takes(tmp_path, capsys) -> None:
    space = next((Path(cli.__file__).parent / "training" / "configs" / "spaces").glob("*.yml"))
    code = cli.main(["sweep", "--space", str(space), "--trials", "1", "--out", str(tmp_path / "study"),
                     "--timesteps", "1e30"])
    assert code == 2
    assert "--timesteps must be in [1, 1e+10]" in capsys.readouterr().err
    assert not (tmp_path / "study").exists()


@pytest.mark.parametrize(("flags", "needle"), [
    (["--trials", "1000000000"], "trials must be an integer >= 1 and <= 10000"),
    (["--trials", "1", "--workers", str((os.cpu_count() or 1) + 1)], "--workers must be in 1.."),
    (["--trials", "1", "--space", "no-such"], "shipped spaces are taken by name from any folder: actions"),
    (["--trials", "1", "--space", "/no/such/dir/actions.yml"], "--space /no/such/dir/actions.yml: cannot"),
])
def test_sweep_refuses_a_budget_or_a_space_it_cannot_take_before_anything_is_written(
        flags, needle, tmp_path, capsys, monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)
    code, _, err = run_cli(["sweep", "--space", "actions", "--out", str(tmp_path / "study"), *flags], capsys)
    assert_one_line_error(code, err, needle)
    assert not (tmp_path / "study").exists()


def test_a_study_whose_creation_was_stopped_is_named_so_on_rejoin(tmp_path, monkeypatch) -> None:
    """A creator stopped while it queued the trials leaves a definition without its ready mark: a
    second ``jointgym sweep`` says so (not that another program made the study)."""
    import optuna

    from jointgym.training.sweep import study as sweep_study

    monkeypatch.setattr(sweep_study, "JOIN_TIMEOUT_S", 0.3)
    storage = f"sqlite:///{tmp_path / 'study.db'}"
    stopped = optuna.create_study(storage=storage, study_name="sweep", direction="minimize")
    stopped.set_user_attr(sweep_study.DEFINITION_ATTR, {"env_id": "x"})
    with pytest.raises(sweep_study.SweepError, match="its creation did not finish"):
        sweep_study._join(optuna.load_study(study_name="sweep", storage=storage), None)


def test_an_option_before_the_command_is_named(capsys) -> None:
    code, _, err = run_cli(["--bogus", "simulate"], capsys)
    assert_one_line_error(code, err, "unknown option '--bogus'; a command comes first: simulate")


def test_bare_jointgym_prints_its_usage_and_the_commands_and_version_says_the_version(capsys) -> None:
    assert cli.main([]) == 2
    err = capsys.readouterr().err
    assert err.startswith("usage: jointgym") and "a command is needed: simulate, paper, evaluate" in err
    with pytest.raises(SystemExit) as caught:
        cli.main(["--version"])
    assert caught.value.code == 0
    from importlib.metadata import version

    assert capsys.readouterr().out.strip() == f"jointgym {version('jointgym')}"


@pytest.mark.parametrize(("argv", "needle"), [
    (["evaluate", "--polcy", "paper"], "unknown option --polcy (did you mean --policy?)"),
    (["evaluate", "--policy", "paper", "--scenaro", "paper"],
     "unknown option --scenaro (did you mean --scenario?)"),
    (["train", "--tmesteps", "5"], "unknown option --tmesteps (did you mean --timesteps?)"),
    (["simulate", "--xyzzy=3"], "unknown option --xyzzy; options: "),
])
def test_an_unknown_option_is_named_before_a_missing_one(argv, needle, tmp_path, capsys, monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)
    code, _, err = run_cli(argv, capsys)
    assert_one_line_error(code, err, needle)
    assert list(tmp_path.iterdir()) == []


def test_an_abbreviated_option_is_a_misspelling_and_writes_nothing(tmp_path, capsys) -> None:
    """``--forc`` is not taken for ``--force`` (nor ``--pol`` for ``--policy``): no folder of results
    is replaced by an option the user did not write out."""
    (tmp_path / "o").mkdir()
    (tmp_path / "o" / "summary.json").write_text("{}")
    for short, whole in (("--forc", "--force"), ("--pol", "--policy")):
        argv = ["evaluate", "--policy", "paper", "--scenario", "paper", "--out", str(tmp_path / "o"), short]
        if short == "--pol":
            argv[-1:] = ["--pol", "zero"]
        code, _, err = run_cli(argv, capsys)
        assert_one_line_error(code, err, f"unknown option {short} (did you mean {whole}")
    assert (tmp_path / "o" / "summary.json").read_text() == "{}"


def _overflowing_policy(folder: Path) -> Path:
    """A copy of the shipped Sensors gain whose weights are 1e308: finite numbers whose products
    are not, so the policy fails in the middle of a run."""
    import shutil

    from jointgym.agents.learned import shipped_policy_dir

    shutil.copytree(shipped_policy_dir("jointgym/TwoBeamSensors-v0", "cma-es"), folder)
    meta = json.loads((folder / "policy.json").read_text())

    def big(value):
        return [big(v) for v in value] if isinstance(value, list) else 1e308

    meta["weights"] = big(meta["weights"])
    (folder / "policy.json").write_text(json.dumps(meta))
    return folder


def test_a_policy_failing_mid_run_is_named_and_its_folder_does_not_block_the_retry(tmp_path, capsys) -> None:
    policy = _overflowing_policy(tmp_path / "bad")
    out = tmp_path / "eval"
    argv = ["evaluate", "--task", "jointgym/TwoBeamSensors-v0", "--policy", f"learned:{policy}",
            "--suite", "standard", "--out", str(out)]
    for _ in range(2):  # the retry runs (and fails the same way), it is not refused
        code, _, err = run_cli(argv, capsys)
        assert_one_line_error(code, err, f"policy learned:{policy}: ")
        assert "already holds results" not in err and "finite" in err
        assert (out / ".unfinished").is_file()
    good = ["evaluate", "--policy", "zero", "--scenario", "paper", "--out", str(out)]
    code, _, err = run_cli(good, capsys)  # another command: the unfinished results are not its to drop
    assert_one_line_error(code, err, "the unfinished results of another command (jointgym evaluate --task")
    assert (out / ".unfinished").is_file()
    assert run_cli([*good, "--force"], capsys)[0] == 0
    assert not (out / ".unfinished").exists() and json.loads((out / "summary.json").read_text())
    code, _, err = run_cli(good, capsys)  # a finished run's folder is kept
    assert_one_line_error(code, err, "already holds results")


def test_the_chain_benchmark_refuses_an_option_it_has_no_use_for(tmp_path, capsys) -> None:
    for value in ("0", "80"):
        code, _, err = run_cli(["benchmark", "--task", "jointgym/BeamChain-v0", "--tune-evaluations", value,
                                "--out", str(tmp_path / "out")], capsys)
        assert_one_line_error(code, err, "(--max-evaluations) is an option of the one-joint tasks")
    assert not (tmp_path / "out").exists()


def test_train_force_replaces_the_run_that_was_there_and_keeps_other_files(tmp_path, capsys) -> None:
    """A CMA-ES run forced into a PPO run's folder leaves nothing of the PPO run (its model, best/,
    tb/ ...) to be resumed or scored by mistake; a file that is no run's stays. A config that
    fails its checks removes nothing."""
    import yaml

    from tests.conftest import TINY_ENV_ID, write_tiny_config

    run = tmp_path / "run"
    (run / "tb" / "my_experiment").mkdir(parents=True)  # no run yet: only --force trains into it
    (run / "tb" / "my_experiment" / "events").write_text("mine")
    fresh = ["train", "--config", write_tiny_config(tmp_path / "ppo.yml"), "--out", str(run),
             "--eval-freq", "512", "--no-progress"]
    code, _, err = run_cli(fresh, capsys)
    assert_one_line_error(code, err, "already holds files that are not a run's (tb); pass --force")
    assert [p.name for p in run.iterdir()] == ["tb"]
    code, _, err = run_cli([*fresh, "--force"], capsys)
    assert code == 0, err
    assert (run / "tb" / "my_experiment" / "events").read_text() == "mine"
    assert {"model.zip", "best", "tb", "weights.pt"} <= {p.name for p in run.iterdir()}
    (run / "notes.txt").write_text("mine")
    es = {"frames": 2, "population": 4, "episodes": 4, "sigma": 0.3, "generations": 2, "eval_every": 1}
    (tmp_path / "es.yml").write_text(yaml.safe_dump({TINY_ENV_ID: {**es, "population": -1}}))
    forced = ["train", "--algo", "cma-es", "--config", str(tmp_path / "es.yml"), "--out", str(run), "--force",
              "--no-progress"]
    code, _, err = run_cli(forced, capsys)
    assert code == 2 and (run / "model.zip").is_file()  # refused before anything was removed
    (tmp_path / "es.yml").write_text(yaml.safe_dump({TINY_ENV_ID: es}))
    forced = ["train", "--algo", "cma-es", "--config", str(tmp_path / "es.yml"), "--out", str(run), "--force",
              "--no-progress"]
    code, _, err = run_cli(forced, capsys)
    assert code == 0, err
    left = {p.name for p in run.iterdir()}
    assert not left & {"model.zip", "best", "tb", "weights.pt", "vecnormalize.pkl", "checkpoints"}, left
    assert {"policy.json", "eval.csv", "config.yml", "notes.txt"} <= left
    assert json.loads((run / "policy.json").read_text())["algo"] == "cma-es"


def test_train_refuses_an_out_holding_a_users_files(tmp_path, capsys) -> None:
    """Files named as a run's (``config.yml``, ``eval.csv``) in a folder that holds no run are the
    user's: refused without ``--force``, unchanged."""
    out = tmp_path / "mine"
    out.mkdir()
    for name in ("config.yml", "eval.csv"):
        (out / name).write_text("mine")
    code, _, err = run_cli(["train", "--timesteps", "1024", "--n-envs", "4", "--out", str(out)], capsys)
    assert_one_line_error(code, err, "already holds files that are not a run's (config.yml, eval.csv)")
    assert all((out / name).read_text() == "mine" for name in ("config.yml", "eval.csv"))


def test_train_refuses_seed_beside_seeds(tmp_path, capsys) -> None:
    code, _, err = run_cli(["train", "--seeds", "0,1", "--seed", "3", "--out", str(tmp_path / "run")], capsys)
    assert_one_line_error(code, err, "--seed and --seeds: give one")
    assert not (tmp_path / "run").exists()


@pytest.mark.parametrize("argv", [
    ["train", "--eval-freq", "2e12"],
    ["sweep", "--heartbeat", "6e1"],
    ["tune-law", "--max-evaluations", "1e1"],
])
def test_every_whole_number_option_takes_the_same_forms(argv, tmp_path, capsys) -> None:
    """One parser for every whole-number option (``2e5`` as ``200000``): a form one command takes is
    not refused by another as "invalid int value"."""
    from jointgym.commands.common import count

    assert count("2e5") == 200000 and count("12") == 12
    with pytest.raises(Exception, match="expected a whole number"):
        count("1.5")
    parsed = cli.build_parser().parse_args([*argv, "--out", str(tmp_path / "o")] if argv[0] != "tune-law"
                                           else argv)
    option = argv[1].lstrip("-").replace("-", "_")
    assert getattr(parsed, option) == int(float(argv[2]))


def test_train_takes_at_most_a_hundred_seeds(tmp_path, capsys) -> None:
    seeds = ",".join(str(k) for k in range(101))
    code, _, err = run_cli(["train", "--seeds", seeds, "--out", str(tmp_path / "run")], capsys)
    assert_one_line_error(code, err, "at most 100 seeds, got 101")
    assert not (tmp_path / "run").exists()


def test_a_failed_seeds_train_is_retried_into_its_folder(tmp_path, capsys, monkeypatch) -> None:
    """``train --seeds`` that fails before a seed is saved leaves ``.unfinished`` beside its seed
    folders: the retry trains there without ``--force``."""
    from jointgym.training import seeds as seeds_module

    out = tmp_path / "five"

    def fail(config, run_dir, seeds, jobs, **options):
        (run_dir / "seed_0").mkdir()
        (run_dir / "seed_0" / "eval.csv").write_text("timesteps,validation_J,wall_s\n")
        raise ValueError("the first seed failed")

    monkeypatch.setattr(seeds_module, "train_seeds", fail)
    argv = ["train", "--seeds", "0,1", "--timesteps", "1024", "--n-envs", "4", "--out", str(out)]
    code, _, err = run_cli(argv, capsys)
    assert_one_line_error(code, err, "the first seed failed")
    assert sorted(p.name for p in out.iterdir()) == [".unfinished", "seed_0"]

    def fail_again(config, run_dir, seeds, jobs, **options):
        raise ValueError("the retry ran")

    monkeypatch.setattr(seeds_module, "train_seeds", fail_again)  # the retry gets past the --out check
    argv = ["train", "--seeds", "0,1", "--timesteps", "1024", "--n-envs", "4", "--out", str(out)]
    code, _, err = run_cli(argv, capsys)
    assert_one_line_error(code, err, "the retry ran")
    monkeypatch.undo()
    mine = tmp_path / "mine"
    (mine / "seed_7").mkdir(parents=True)  # a folder of seed_7 the run would not write is not its own
    (mine / ".unfinished").write_text("an unfinished run of: jointgym train\n")
    code, _, err = run_cli(["train", "--seeds", "0,1", "--out", str(mine)], capsys)
    assert_one_line_error(code, err, "already holds files that are not a run's")


@pytest.mark.parametrize("argv", [
    ["evaluate", "--scenario", "paper", "--policy", "paper", "--out", "{out}"],
    ["tune-law", "--episodes", "2", "--max-evaluations", "2"],
    ["paper", "--fast", "--out", "{out}"],
], ids=lambda argv: argv[0])
def test_every_long_command_draws_a_bar_unless_told_not_to(argv, tmp_path, capsys) -> None:
    """A progress bar (carriage-return frames on stderr) by default; ``--no-progress`` none, so
    that a log holds the messages alone (the benchmark's: with the JSON files' test above)."""
    for flag, framed in (([], True), (["--no-progress"], False)):
        words = [word.replace("{out}", str(tmp_path / f"out{len(flag)}")) for word in argv]
        code, _, err = run_cli([*words, *flag], capsys)
        assert code == 0 and ("\r" in err) == framed, (flag, err[-300:])
