"""Bad command-line input: one line on stderr naming what is wrong, exit status 2."""

from __future__ import annotations

from pathlib import Path

import pytest

from ortho_gym.cli import main

BASE = ["evaluate", "--env", "OrthoGym/PlanarCircle-v2", "--controllers", "hybrid"]
BASE += ["--episodes", "1", "--no-plots", "duration=0.3"]


def run(args: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str]:
    status = main(args)
    err = capsys.readouterr().err
    return status, err


def assert_one_line_error(status: int, err: str, *needles: str) -> None:
    assert status == 2, err
    assert err.count("\n") == 1 and "Traceback" not in err, err
    for needle in needles:
        assert needle in err, (needle, err)


def test_out_is_a_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    file = tmp_path / "afile"
    file.write_text("", encoding="utf-8")
    assert_one_line_error(*run([*BASE, "--out", str(file)], capsys), str(file), "is a file")
    under = file / "sub"
    assert_one_line_error(*run([*BASE, "--out", str(under)], capsys), str(under), "is under")


@pytest.mark.parametrize(
    ("content", "needle"),
    [("[1, 2]", "must hold a JSON object, got a list"), ("{bad", "is not a valid JSON file")],
)
def test_a_broken_run_json_is_named(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], content: str, needle: str
) -> None:
    (tmp_path / "run.json").write_text(content, encoding="utf-8")
    (tmp_path / "episodes.csv").write_text("env_id\n", encoding="utf-8")
    status, err = run([*BASE, "--out", str(tmp_path)], capsys)
    assert_one_line_error(status, err, str(tmp_path / "run.json"), needle)


@pytest.mark.parametrize("value", ['"x"', "[1]", "true", "null"])
def test_controller_params_of_a_wrong_type(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], value: str
) -> None:
    params = f'{{"hybrid": {{"alpha": {value}}}}}'
    args = [*BASE, "--out", str(tmp_path), "--controller-params", params]
    assert_one_line_error(*run(args, capsys), "'alpha'", "'hybrid'", "must be a number")


def test_controller_params_that_are_not_an_object(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    args = [*BASE, "--out", str(tmp_path), "--controller-params", '{"hybrid": 3}']
    assert_one_line_error(*run(args, capsys), "'hybrid'", "JSON object")
