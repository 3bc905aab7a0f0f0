"""Compute time per step: wall time of ``Driver.step`` [ms], and the Driver's solver failures.

A solver failure is a step whose ``Command.solver.success`` is ``False``; Drivers without a
solver (``Command.solver is None``) report nothing and have none.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from udmc_sumo.driver import Command


class TimingMonitor:
    def __init__(self) -> None:
        self.step_ms: list[float] = []
        self.solver_failures = 0
        self.solver_steps = 0

    def step(self, command: Command, step_ms: float) -> dict[str, Any]:
        self.step_ms.append(float(step_ms))
        failed = False
        if command.solver is not None:
            self.solver_steps += 1
            failed = not command.solver.success
            self.solver_failures += failed
        return {"solver_failed": failed}

    def summary(self) -> dict[str, Any]:
        ms = np.asarray(self.step_ms, dtype=float)
        if len(ms) == 0:
            stats: dict[str, Any] = dict.fromkeys(
                ("step_ms_mean", "step_ms_std", "step_ms_p50", "step_ms_p99", "step_ms_max"))
        else:
            stats = {"step_ms_mean": float(ms.mean()),
                     "step_ms_std": float(ms.std(ddof=1 if len(ms) > 1 else 0)),
                     "step_ms_p50": float(np.percentile(ms, 50)),
                     "step_ms_p99": float(np.percentile(ms, 99)),
                     "step_ms_max": float(ms.max())}
        stats = {k: None if v is None else round(v, 4) for k, v in stats.items()}
        return {**stats, "solver_failures": self.solver_failures,
                "solver_steps": self.solver_steps}
