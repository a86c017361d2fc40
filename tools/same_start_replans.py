#!/usr/bin/env python3
"""Same-start warm re-plans (docs/core_study.md, "Ninth step"): a newer estimate of the same
capture start, the target's spin rate scaled, planned warm from the first plan with IPOPT's
usual start and with the barrier started low (``PlanningService.plan(warm_same_start=True)``).

    .venv/bin/python tools/same_start_replans.py [--cases paper_sc_target paper_vega_rb] [--spins 1.003 1.01 1.02]

One plan per line (the default method, the bundled scenario): status, whether step 2 stayed
warm (or fell back to the cold pipeline), its iterations, the solver's seconds and t_f.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from ff_planner.bench import DEFAULT_METHODS, _service_for

DEFAULT_SPEC = DEFAULT_METHODS[1]
"""``ff-planner bench``'s "default" row: the planner's default settings."""


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--cases", nargs="+", default=["paper_sc_target", "paper_vega_rb"])
    ap.add_argument("--spins", nargs="+", type=float, default=[1.003, 1.01, 1.02])
    args = ap.parse_args(argv)
    for case in args.cases:
        service, request = _service_for(case, DEFAULT_SPEC)
        service.warm_up()
        first = service.plan(request, name=f"{case} first")
        print(f"{case}: first plan {first.status.name.lower()}, {first.solve.iterations} iterations, t_f {first.tf:.3f} s", flush=True)
        state = first.target.state
        for spin in args.spins:
            newer = dataclasses.replace(state, angular_velocity=spin * np.asarray(state.angular_velocity, dtype=float))
            again = dataclasses.replace(request, target_state=newer, state_at_tf=False)
            for low in (False, True):
                plan = service.plan(again, name=f"{case} x{spin}", warm_start=first, warm_same_start=low)
                how = "warm" if plan.solve.warm_started else "cold after the warm start"
                print(
                    f"  spin x{spin:g}, {'low barrier' if low else 'usual start'}: {plan.status.name.lower()}, {how}, "
                    f"{plan.solve.iterations} iterations, {plan.solve.total_s:.3f} s, t_f {plan.tf:.3f} s",
                    flush=True,
                )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
