"""`winnow` command-line errors are one line that says what to fix, never a traceback."""

from __future__ import annotations

import pytest

from server.cli import main


def _run(capsys, *argv):
    code = main(list(argv))
    out = capsys.readouterr()
    return code, out.out, out.err


def test_unknown_task_lists_the_known_ones(capsys):
    code, _, err = _run(capsys, "train", "--task", "no-such-task", "--emulator")
    assert code == 2
    assert err.count("\n") == 1
    assert "unknown task 'no-such-task'" in err and "reacher-two-targets" in err


def test_a_distribution_learning_task_cannot_be_trained(capsys):
    code, _, err = _run(capsys, "train", "--task", "walker2d", "--emulator")
    assert code == 2
    assert err.count("\n") == 1
    assert "no target task" in err and "halfcheetah-backward" in err


def test_serve_refuses_a_distribution_learning_task(capsys, tmp_path):
    code, _, err = _run(capsys, "serve", "--task", "hopper", "--data-dir", str(tmp_path / "d"))
    assert code == 2 and err.count("\n") == 1 and "no target task" in err
    assert not (tmp_path / "d").exists()  # refused before anything was made


def test_tasks_lists_every_task(capsys):
    code, out, _ = _run(capsys, "tasks")
    assert code == 0
    for name in ("mountaincar-two-peaks", "reacher-two-targets", "halfcheetah-backward", "hopper"):
        assert name in out


def test_bad_budget_is_a_usage_error(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["train", "--budget", "huge", "--emulator"])
    assert exc.value.code == 2
    assert "invalid choice: 'huge'" in capsys.readouterr().err


def test_unwritable_data_dir(capsys, tmp_path):
    # A path below a regular file can never be created, for root too.
    blocker = tmp_path / "file"
    blocker.write_text("x")
    code, _, err = _run(capsys, "train", "--emulator", "--data-dir", str(blocker / "d"))
    assert code == 2
    assert err.startswith("winnow: error: data folder") and "--data-dir" in err


def test_bad_emulator_setting(capsys, tmp_path):
    code, _, err = _run(
        capsys, "train", "--emulator", "--mistake-rate", "2", "--data-dir", str(tmp_path)
    )
    assert code == 2 and "mistake_rate must be in [0, 1]" in err


def test_bad_episode_steps(capsys, tmp_path):
    code, _, err = _run(
        capsys, "train", "--emulator", "--episode-steps", "0", "--data-dir", str(tmp_path)
    )
    assert code == 2 and err.count("\n") == 1 and "episode steps must be at least 1" in err


def test_cost_obs_past_the_observation_is_refused_before_a_run_is_made(capsys, tmp_path):
    data = tmp_path / "d"
    code, _, err = _run(
        capsys, "train", "--emulator", "--task", "reacher-two-targets",
        "--set", "irl.cost_obs=6,8", "--data-dir", str(data),
    )  # fmt: skip
    assert code == 2 and err.count("\n") == 1
    assert "irl.cost_obs 6,8: reacher-two-targets's observation has 8 coordinates" in err
    assert not list(data.glob("runs/*"))  # no half-made run in the store's folder
    code, _, err = _run(capsys, "train", "--emulator", "--set", "irl.cost_obs=1,1")
    assert code == 2 and "distinct observation indices" in err


def test_train_without_emulator_points_to_serve(capsys, tmp_path):
    code, _, err = _run(capsys, "train", "--data-dir", str(tmp_path))
    assert code == 2 and "winnow serve" in err


def test_tasks_lists_shipped_tasks(capsys):
    code, out, _ = _run(capsys, "tasks")
    assert code == 0
    assert "mountaincar-two-peaks" in out and "reacher-two-targets" in out
    assert "demos shipped" in out


def test_render_without_a_store_says_which_folder(capsys, tmp_path):
    code, _, err = _run(
        capsys, "render", "--run", "1", "--episode", "1", "--data-dir", str(tmp_path)
    )
    assert code == 2 and "no store in" in err and "--data-dir" in err


def test_render_odd_width_is_refused(capsys, tmp_path):
    from trainer.run import open_store

    open_store(tmp_path)
    code, _, err = _run(
        capsys,
        "render",
        "--run",
        "1",
        "--episode",
        "1",
        "--data-dir",
        str(tmp_path),
        "--width",
        "101",
    )
    assert code == 2 and "even" in err


def test_render_unknown_run(capsys, tmp_path):
    from trainer.run import open_store

    open_store(tmp_path)
    code, _, err = _run(
        capsys, "render", "--run", "4", "--episode", "1", "--data-dir", str(tmp_path)
    )
    assert code == 2 and "no run 4" in err


def test_help_gives_each_option_its_whole_sentence(capsys):
    """Option help comes from the settings' docstrings; none is cut off mid-sentence."""
    from server.cli import field_docs
    from trainer.config import TransferConfig
    from trainer.emulator import EmulatorSettings

    docs = field_docs(TransferConfig) | field_docs(EmulatorSettings)
    assert docs["beta"].endswith("pulls the policy back to them).")
    for name, text in docs.items():
        assert text.endswith((".", ")")), f"{name}: {text!r}"
        assert text.count("(") == text.count(")"), f"{name}: {text!r}"
