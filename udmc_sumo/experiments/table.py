"""Many episodes' ``summary.json`` -> one table in the layout of the paper's Table III.

``summaries_frame`` reads the files (one numeric row per episode); ``summaries_table`` groups
them by method (the Driver's variant, e.g. ``udmc``, ``udmc[paper]``, ``udmc[no_ttc]``; the
Driver's name for summaries that predate variants) and scenario into the paper's columns:

=========================  ===============================================================
Method, Scenario           the variant; the scenario's display name (``ML-ACC``, ...)
Success                    x/N: episodes that reached the goal with no collision and no rule
                           violation, of all N in the group; one that ended on the time limit
                           (or by an error) is a failure
Comp. Time (ms)            mean ± standard deviation of the Driver's wall time per step, over
                           all steps of all episodes of the group (pooled)
Col., TRV, IB              collisions, traffic rule violations, impolite events (totals)
TTC < 1.5 s (s) (valid %)  time with TTC below the threshold, mean ± sd over the episodes, and
                           the share of steps with a leader, averaged
Travel Time (s)            mean ± sd over the episodes that reached the goal only (``n/a`` if
                           none did): a failed episode has no travel time, Success shows it
=========================  ===============================================================

``to_markdown`` formats such a table as a Markdown pipe table (no extra dependency).
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

SCENARIO_NAMES = {"ml_acc": "ML-ACC", "roundabout": "Roundabout", "sig_inter": "Sig-Inter",
                  "mix_t_u": "Mix-T-U"}
"""Display names of the paper's four scenarios, in the paper's order."""

COLUMNS = ("Method", "Scenario", "Success", "Comp. Time (ms)", "Col.", "TRV", "IB",
           "TTC < 1.5 s (s) (valid %)", "Travel Time (s)")

_FIELDS = ("scenario", "driver", "variant", "seed", "reached_goal", "end_reason",
           "travel_time_s", "steps", "collisions", "rule_violations", "impolite", "ttc_alarm_s",
           "ttc_valid_fraction", "step_ms_mean", "step_ms_std", "metric_steps")


def summary_files(paths_or_dirs: Iterable[Path | str]) -> list[Path]:
    """``summary.json`` files given directly or found anywhere under the given folders."""
    found: list[Path] = []
    for p in map(Path, paths_or_dirs):
        if p.is_dir():
            found += sorted(p.rglob("summary.json"))
        elif p.is_file():
            found.append(p)
        else:
            raise FileNotFoundError(f"no such file or folder: {p}")
    return found


def summaries_frame(paths_or_dirs: Iterable[Path | str]) -> pd.DataFrame:
    """One row per episode with the fields the table needs (missing ones as NaN) and ``path``."""
    rows = []
    for path in summary_files(paths_or_dirs):
        data: dict[str, Any] = json.loads(path.read_text(encoding="utf-8"))
        rows.append({**{k: data.get(k) for k in _FIELDS}, "path": str(path)})
    frame = pd.DataFrame(rows, columns=[*_FIELDS, "path"])
    frame["variant"] = frame["variant"].fillna(frame["driver"])
    for col in ("travel_time_s", "steps", "collisions", "rule_violations", "impolite",
                "ttc_alarm_s", "ttc_valid_fraction", "step_ms_mean", "step_ms_std",
                "metric_steps"):
        frame[col] = pd.to_numeric(frame[col], errors="coerce")
    return frame


def _pooled(means: np.ndarray, stds: np.ndarray, counts: np.ndarray) -> tuple[float, float]:
    """Mean and (sample) standard deviation of the union of groups given per group."""
    ok = np.isfinite(means) & (counts > 0)
    m, s, n = means[ok], np.nan_to_num(stds[ok]), counts[ok]
    total = n.sum()
    if total == 0:
        return math.nan, math.nan
    mean = float((n * m).sum() / total)
    if total < 2:
        return mean, 0.0
    ss = ((n - 1) * s**2).sum() + (n * (m - mean) ** 2).sum()
    return mean, float(math.sqrt(ss / (total - 1)))


def _scenario_order(name: str) -> tuple[int, str]:
    order = list(SCENARIO_NAMES)
    return (order.index(name), name) if name in order else (len(order), name)


def _count(values: pd.Series) -> str:
    return "?" if values.isna().all() else str(int(values.sum()))


def _mean_sd(values: pd.Series) -> str:
    v = values.dropna()
    if v.empty:
        return "n/a"
    sd = float(v.std(ddof=1)) if len(v) > 1 else 0.0
    return f"{v.mean():.2f} ± {sd:.2f}"


def _successes(g: pd.DataFrame) -> int:
    """Episodes that reached the goal with a known zero of collisions and rule violations."""
    ok = g["reached_goal"].eq(True) & g["collisions"].eq(0) & g["rule_violations"].eq(0)
    return int(ok.sum())


def summaries_table(paths_or_dirs: Iterable[Path | str]) -> pd.DataFrame:
    """The Table III layout (module docstring), one row per (method, scenario), as strings."""
    frame = summaries_frame(paths_or_dirs)
    out = []
    if frame.empty:
        return pd.DataFrame(columns=list(COLUMNS))
    groups = frame.groupby(["variant", "scenario"], sort=False)
    keys = sorted(groups.groups, key=lambda k: (str(k[0]), *_scenario_order(str(k[1]))))
    for variant, scenario in keys:
        g = groups.get_group((variant, scenario))
        counts = g["metric_steps"].fillna(g["steps"]).fillna(0).to_numpy(dtype=float)
        mean, sd = _pooled(g["step_ms_mean"].to_numpy(dtype=float),
                           g["step_ms_std"].to_numpy(dtype=float), counts)
        alarm, valid = _mean_sd(g["ttc_alarm_s"]), g["ttc_valid_fraction"].mean()
        reached = g.loc[g["reached_goal"].eq(True), "travel_time_s"]
        out.append({
            "Method": str(variant),
            "Scenario": SCENARIO_NAMES.get(str(scenario), str(scenario)),
            "Success": f"{_successes(g)}/{len(g)}",
            "Comp. Time (ms)": "n/a" if math.isnan(mean) else f"{mean:.2f} ± {sd:.2f}",
            "Col.": _count(g["collisions"]),
            "TRV": _count(g["rule_violations"]),
            "IB": _count(g["impolite"]),
            "TTC < 1.5 s (s) (valid %)": "n/a" if alarm == "n/a" else
            f"{alarm} ({100.0 * valid:.1f}%)",
            "Travel Time (s)": _mean_sd(reached),
        })
    return pd.DataFrame(out, columns=list(COLUMNS))


def to_markdown(table: pd.DataFrame) -> str:
    """A Markdown pipe table of ``table``'s cells (text left-aligned, the rest right-aligned)."""
    cols = [str(c) for c in table.columns]
    cells = [[str(v) for v in row] for row in table.itertuples(index=False)]
    widths = [max([len(c), 3, *(len(r[i]) for r in cells)]) for i, c in enumerate(cols)]
    left = {"Method", "Scenario"}

    def fmt(values: list[str]) -> str:
        return "| " + " | ".join(v.ljust(w) if c in left else v.rjust(w)
                                 for v, w, c in zip(values, widths, cols, strict=True)) + " |"

    rule = "|" + "|".join((":" + "-" * (w + 1)) if c in left else ("-" * (w + 1) + ":")
                          for w, c in zip(widths, cols, strict=True)) + "|"
    return "\n".join([fmt(cols), rule, *(fmt(r) for r in cells)])
