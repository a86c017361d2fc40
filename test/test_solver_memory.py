"""glibc's malloc is told to keep the solver's work memory (``ff_planner.solver_memory``), once
per process, unless switched off; without glibc it says so and changes nothing."""

from __future__ import annotations

import ctypes
import platform

import pytest

from ff_planner import solver_memory


@pytest.fixture
def fresh(monkeypatch):
    monkeypatch.setattr(solver_memory, "_result", None)
    return solver_memory


@pytest.mark.skipif(platform.system() != "Linux" or platform.libc_ver()[0] != "glibc", reason="glibc only")
def test_glibc_takes_every_setting_and_the_answer_is_kept(fresh, monkeypatch) -> None:
    monkeypatch.delenv(fresh.ENV_SWITCH, raising=False)
    assert fresh.tune_malloc() == "tuned"
    monkeypatch.setenv(fresh.ENV_SWITCH, "off")
    assert fresh.tune_malloc() == "tuned"  # once per process: a later switch does not undo it


@pytest.mark.parametrize("value", ["off", "0", "No", "false"])
def test_the_switch_keeps_the_defaults(fresh, monkeypatch, value) -> None:
    calls = []
    monkeypatch.setattr(ctypes, "CDLL", lambda *a, **k: calls.append(a))
    monkeypatch.setenv(fresh.ENV_SWITCH, value)
    assert fresh.tune_malloc() == f"off ({fresh.ENV_SWITCH})"
    assert calls == []  # the C library was not even opened


def test_without_mallopt_it_says_so(fresh, monkeypatch) -> None:
    def no_libc(*args, **kwargs):
        raise OSError("no such library")

    monkeypatch.delenv(fresh.ENV_SWITCH, raising=False)
    monkeypatch.setattr(ctypes, "CDLL", no_libc)
    assert fresh.tune_malloc() == "not available (no glibc mallopt)"


def test_a_refused_setting_is_named(fresh, monkeypatch) -> None:
    class FakeLibc:
        @staticmethod
        def mallopt(param, value):  # refuses the top pad only
            return 0 if param == -2 else 1

    monkeypatch.delenv(fresh.ENV_SWITCH, raising=False)
    monkeypatch.setattr(ctypes, "CDLL", lambda *a, **k: FakeLibc())
    assert fresh.tune_malloc() == "partly tuned (refused: M_TOP_PAD)"
