"""One table from errors to answers (``ff_planner.outcomes``): every error class has an
outcome, no code raises the base class, and the CLI's exit codes follow the table."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

from ff_planner import cli, cli_tools, errors
from ff_planner.outcomes import ERROR_TABLE, EXIT_ENVIRONMENT, EXIT_INVALID, outcome_of
from ff_planner.status import PlanStatus

PACKAGE = Path(__file__).resolve().parents[1] / "ff_planner"


def test_every_error_class_has_its_own_row() -> None:
    classes = [getattr(errors, name) for name in errors.__all__ if name != "FFPlannerError"]
    rows = {kind for kind, _ in ERROR_TABLE}
    assert all(any(issubclass(c, r) for r in rows) for c in classes), [c for c in classes if not any(issubclass(c, r) for r in rows)]


@pytest.mark.parametrize(
    ("exc", "status", "code"),
    [
        (errors.BridgeError("no bridge"), PlanStatus.ERROR, EXIT_ENVIRONMENT),
        (errors.EnvironmentFailure("no compiler"), PlanStatus.ERROR, EXIT_ENVIRONMENT),
        (errors.ServiceClosed("closed"), PlanStatus.ERROR, EXIT_ENVIRONMENT),
        (errors.ScenarioError("f.yaml", "target.mass", "missing"), PlanStatus.REFUSED, EXIT_INVALID),
        (errors.RefusedInput("stale"), PlanStatus.REFUSED, EXIT_INVALID),
        (errors.RequestError("t_f"), PlanStatus.REFUSED, EXIT_INVALID),
        (errors.PlanFileError("plan.json: schema"), PlanStatus.REFUSED, EXIT_INVALID),
        (errors.FFPlannerError("something else"), PlanStatus.ERROR, EXIT_INVALID),
        (ValueError("a bug"), PlanStatus.ERROR, EXIT_INVALID),
    ],
)
def test_outcome_of_each_kind(exc: BaseException, status: PlanStatus, code: int) -> None:
    outcome = outcome_of(exc)
    assert (outcome.status, outcome.exit_code) == (status, code)


def base_raises(package: Path = PACKAGE) -> list[str]:
    """'file:line' of every ``raise FFPlannerError(...)``: each raise names its kind."""
    found = []
    for path in sorted(package.rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Raise) and isinstance(node.exc, ast.Call) and getattr(node.exc.func, "id", "") == "FFPlannerError":
                found.append(f"{path.relative_to(package.parent)}:{node.lineno}")
    return found


def test_no_code_raises_the_base_class() -> None:
    assert base_raises() == []


def test_the_raise_check_finds_one(tmp_path: Path) -> None:
    pkg = tmp_path / "ff_planner"
    pkg.mkdir()
    (pkg / "x.py").write_text("def f():\n    raise FFPlannerError('vague')\n")
    assert base_raises(pkg) == ["ff_planner/x.py:2"]


def test_the_cli_exits_4_for_the_environment_and_2_for_the_input(monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    def missing(_args: object) -> int:
        raise errors.EnvironmentFailure("no C compiler found")

    monkeypatch.setattr(cli_tools, "cmd_bench", missing)
    assert cli.main(["bench"]) == EXIT_ENVIRONMENT
    assert "bench: environment: no C compiler found" in capsys.readouterr().err

    def bad(_args: object) -> int:
        raise errors.SettingsError("nodes must be >= 3")

    monkeypatch.setattr(cli_tools, "cmd_bench", bad)
    assert cli.main(["bench"]) == EXIT_INVALID
    assert "bench: nodes must be >= 3" in capsys.readouterr().err
