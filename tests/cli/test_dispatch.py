"""``ortho-gym`` imports only the subcommand it runs; ``--help`` lists every one."""

from __future__ import annotations

import subprocess
import sys

import pytest

from ortho_gym.cli import SUBCOMMANDS, build_parser, main


def test_each_listed_help_line_is_its_commands() -> None:
    for entry in SUBCOMMANDS:
        command = entry.command()
        assert (command.name, command.help) == (entry.name, entry.help)


def test_help_lists_every_command(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["--help"]) == 0
    out = " ".join(capsys.readouterr().out.split())  # argparse wraps the help lines
    assert all(entry.name in out and entry.help in out for entry in SUBCOMMANDS)


def test_an_unknown_command_is_a_usage_error(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["polish"]) == 2
    assert "invalid choice: 'polish'" in capsys.readouterr().err


def test_the_full_parser_configures_every_command() -> None:
    parser = build_parser()
    args = parser.parse_args(["list"])
    assert callable(args._run)


def imported_after(argv: list[str]) -> set[str]:
    """The modules a fresh interpreter has imported after ``main(argv)``."""
    code = (
        "import sys\n"
        "from ortho_gym.cli import main\n"
        f"status = main({argv!r})\n"
        "print(' '.join(sorted(sys.modules)))\n"
    )
    done = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=300, check=True
    )
    return set(done.stdout.split()[-1].split()) | set(done.stdout.split())


def test_help_imports_no_command_module() -> None:
    modules = imported_after(["--help"])
    assert not {f"ortho_gym.cli.{entry.module}" for entry in SUBCOMMANDS} & modules
    assert "torch" not in modules and "ortho_gym.envs.contact_env" not in modules


def test_a_command_imports_only_its_own_module() -> None:
    modules = imported_after(["list"])
    assert "ortho_gym.cli.listing" in modules
    assert not {"ortho_gym.cli.train", "ortho_gym.cli.benchmark", "torch"} & modules


def test_list_reads_the_registry_without_the_controllers_or_the_simulator() -> None:
    modules = imported_after(["list"])
    heavy = {"numba", "scipy", "pinocchio", "pybullet", "torch", "ortho_gym.baselines.hybrid"}
    assert not heavy & modules


def test_the_lazy_names_of_baselines_are_its_all() -> None:
    import ortho_gym.baselines as baselines

    assert sorted(baselines.__all__) == sorted(baselines._HOMES)
    assert all(getattr(baselines, name) is not None for name in baselines.__all__)
