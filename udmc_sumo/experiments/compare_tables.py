"""A comparison's store -> the layout of the paper's Tables III (methods) and IV (ablations).

One row per variant and scenario, over its seeds:

=========================  ===============================================================
Method, Scenario           the variant's label (``udmc --no-ttc``); the scenario's name
Comp. Time (ms)            mean ± sd of the Driver's step time, pooled over every step
Col., TRV, IB              collisions, rule violations, impolite events (totals)
TTC < 1.5 s (s) (valid %)  time with TTC under the threshold, share of steps with a leader
Travel Time (s)            mean ± sd over the trials that reached the goal
Success                    goal, no collision, no rule violation: x/N (N every trial of the
                           row, also one that failed to run)
=========================  ===============================================================
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from udmc_sumo.experiments.sweep_spec import TABLE_V_SCENARIOS
from udmc_sumo.experiments.table import SCENARIO_NAMES, to_markdown
from udmc_sumo.experiments.trial_store import TrialStore

COLUMNS = ("Method", "Scenario", "Comp. Time (ms)", "Col.", "TRV", "IB",
           "TTC < 1.5 s (s) (valid %)", "Travel Time (s)", "Success")


def _pooled_ms(group: list[dict[str, Any]]) -> str:
    """Mean ± sd over the union of every trial's steps, from each trial's mean, sd and count."""
    m = np.array([r.get("step_ms_mean") or math.nan for r in group], dtype=float)
    s = np.nan_to_num(np.array([r.get("step_ms_std") or 0.0 for r in group], dtype=float))
    n = np.array([r.get("metric_steps") or r.get("steps") or 0 for r in group], dtype=float)
    ok = np.isfinite(m) & (n > 0)
    m, s, n = m[ok], s[ok], n[ok]
    if n.sum() == 0:
        return "n/a"
    mean = float((n * m).sum() / n.sum())
    ss = ((n - 1) * s**2).sum() + (n * (m - mean) ** 2).sum()
    sd = math.sqrt(ss / (n.sum() - 1)) if n.sum() > 1 else 0.0
    return f"{mean:.2f} ± {sd:.2f}"


def _total(group: list[dict[str, Any]], key: str) -> str:
    values = [r.get(key) for r in group if r.get("status") == "ok"]
    return "n/a" if not values else str(int(sum(v or 0 for v in values)))


def _row(variant: str, scenario: str, group: list[dict[str, Any]]) -> dict[str, str]:
    ok = [r for r in group if r.get("status") == "ok"]
    alarms = [r["ttc_alarm_s"] for r in ok if r.get("ttc_alarm_s") is not None]
    valid = [r["ttc_valid_fraction"] for r in ok if r.get("ttc_valid_fraction") is not None]
    times = [r["travel_time_s"] for r in ok if r.get("reached_goal")]
    wins = sum(bool(r.get("reached_goal")) and r.get("collisions") == 0
               and r.get("rule_violations") == 0 for r in ok)
    return {
        "Method": variant, "Scenario": SCENARIO_NAMES.get(scenario, scenario),
        "Comp. Time (ms)": _pooled_ms(ok),
        "Col.": _total(group, "collisions"), "TRV": _total(group, "rule_violations"),
        "IB": _total(group, "impolite"),
        "TTC < 1.5 s (s) (valid %)": "n/a" if not alarms else
        f"{np.mean(alarms):.2f} ({100 * np.mean(valid or [math.nan]):.1f}%)",
        "Travel Time (s)": "n/a" if not times else
        f"{np.mean(times):.2f} ± {np.std(times, ddof=1) if len(times) > 1 else 0.0:.2f}",
        "Success": f"{wins}/{len(group)}",
    }


def compare_table(records: Sequence[dict[str, Any]], variants: Sequence[str]) -> pd.DataFrame:
    """Rows for ``variants`` (in that order) x scenarios (the paper's order first)."""
    groups: dict[tuple[str, str], list[dict[str, Any]]] = {}
    for r in records:
        t = r["trial"]
        groups.setdefault((t.get("variant") or t["driver"], t["scenario"]), []).append(r)
    order = {name: i for i, name in enumerate(TABLE_V_SCENARIOS)}
    rows = []
    for variant in variants:
        scenarios = sorted({s for v, s in groups if v == variant},
                           key=lambda s: (order.get(s, len(order)), s))
        rows += [_row(variant, s, groups[(variant, s)]) for s in scenarios]
    return pd.DataFrame(rows, columns=list(COLUMNS))


def write_compare_tables(out: Path, methods: Sequence[str], ablations: Sequence[str],
                         keys: set[str] | None = None) -> tuple[str, list[Path]]:
    """``table_iii.md/.csv`` (methods), ``table_iv.md/.csv`` (the full method, the first of
    ``methods``, beside its ablations) and ``compare.md`` with both; only the records whose key
    is in ``keys`` when given (the comparison asked for, not older trials in the folder)."""
    records = [r for r in TrialStore(out).records().values() if keys is None or r["key"] in keys]
    parts, written = [f"# Comparison {out}", ""], []
    for name, title, variants in (
            ("table_iii", "Methods (the paper's Table III)", list(methods)),
            ("table_iv", "Ablations (the paper's Table IV)",
             [*methods[:1], *ablations] if ablations else [])):
        if not variants:
            continue
        table = compare_table(records, variants)
        md = to_markdown(table)
        (out / f"{name}.md").write_text(md + "\n", encoding="utf-8")
        table.to_csv(out / f"{name}.csv", index=False)
        written += [out / f"{name}.md", out / f"{name}.csv"]
        parts += [f"## {title}", "", md, ""]
    text = "\n".join(parts)
    (out / "compare.md").write_text(text, encoding="utf-8")
    return text, [out / "compare.md", *written]
