"""A sweep's store -> the paper's Table V layout, and its failures by class (Table VII's
evidence).

``trials_frame`` flattens the records; ``robustness_table`` gives one row per scenario, variant
and value of every swept parameter:

=====================  ==================================================================
Success (%) [95 % CI]  trials that reached the goal with no collision and no rule violation,
                       with the Wilson score interval; every trial counts, also one that
                       failed (timed out, died, raised)
Safe (%)               the paper's criterion: trials with no collision and no rule
                       violation, whether or not they reached the goal in time
Col., TRV              trials with a collision, with a rule violation, as x/N
Travel Time (s)        mean ± sd over the trials that reached the goal
Step Time (ms)         mean ± sd of the trials' mean Driver step time
Failed                 trials with no episode result: time-outs, dead workers, errors
=====================  ==================================================================

``failure_classes`` counts each way a trial was not a success (a collision with a vehicle or a
pedestrian, on a lane or in a junction; each rule violation kind; the time limit; a time-out;
a dead worker; an error; and, separately, trials with solver fallbacks), with one example each.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import pandas as pd

from udmc_sumo.experiments.sweep_spec import SWEPT, TABLE_V_SCENARIOS
from udmc_sumo.experiments.trial_store import TrialStore

Z_95 = 1.959963984540054


def wilson_interval(successes: int, n: int, z: float = Z_95) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion (``(nan, nan)`` for n = 0)."""
    if n == 0:
        return math.nan, math.nan
    p = successes / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z / (1 + z * z / n) * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    return max(0.0, centre - half), min(1.0, centre + half)


def _flat(record: dict[str, Any]) -> dict[str, Any]:
    trial = record["trial"]
    ok = record.get("status") == "ok"
    collisions, violations = record.get("collisions"), record.get("rule_violations")
    return {
        "key": record["key"], "scenario": trial["scenario"],
        "variant": trial.get("variant") or trial["driver"], "seed": trial["seed"],
        "vehicles": trial["traffic"]["vehicles"],
        "pedestrians": trial["traffic"].get("pedestrians"), **trial["perturbation"],
        "status": record.get("status"), "failure": record.get("failure", ""),
        "end_reason": record.get("end_reason"), "reached_goal": bool(record.get("reached_goal")),
        "collided": ok and bool(collisions), "violated": ok and bool(violations),
        "success": ok and bool(record.get("reached_goal")) and collisions == 0
        and violations == 0,
        "safe": ok and collisions == 0 and violations == 0,
        "travel_time_s": record.get("travel_time_s"), "step_ms_mean": record.get("step_ms_mean"),
        "solver_failures": record.get("solver_failures") or 0,
        "wall_s": record.get("wall_s"), "run_dir": record.get("run_dir", ""),
    }


def trials_frame(out: Path) -> pd.DataFrame:
    records = TrialStore(out).records()
    if not records:
        raise FileNotFoundError(f"{out}: no trial records in {out / 'trials'} (not a sweep "
                                "folder, or nothing finished yet)")
    frame = pd.DataFrame([_flat(r) for r in records.values()])
    for col in ("travel_time_s", "step_ms_mean", "wall_s"):
        frame[col] = pd.to_numeric(frame[col], errors="coerce")
    return frame


def swept_parameters(frame: pd.DataFrame) -> list[str]:
    """The parameters with more than one value in this sweep."""
    return [p for p in SWEPT if frame[p].nunique(dropna=False) > 1]


def _mean_sd(values: pd.Series) -> str:
    v = values.dropna()
    if v.empty:
        return "n/a"
    return f"{v.mean():.2f} ± {v.std(ddof=1) if len(v) > 1 else 0.0:.2f}"


def robustness_table(frame: pd.DataFrame) -> pd.DataFrame:
    """The Table V layout (module docstring), as strings, and the numbers behind it."""
    by = ["scenario", "variant", *swept_parameters(frame)]
    rows = []
    for key, g in frame.groupby(by, sort=True, dropna=False):
        n, k = len(g), int(g["success"].sum())
        lo, hi = wilson_interval(k, n)
        row = dict(zip(by, key, strict=True))
        row.update({
            "Trials": n,
            "Success (%)": f"{100 * k / n:.1f}",
            "95 % CI": f"[{100 * lo:.1f}, {100 * hi:.1f}]",
            "Safe (%)": f"{100 * g['safe'].mean():.1f}",
            "Col.": f"{int(g['collided'].sum())}/{n}",
            "TRV": f"{int(g['violated'].sum())}/{n}",
            "Travel Time (s)": _mean_sd(g.loc[g["reached_goal"], "travel_time_s"]),
            "Step Time (ms)": _mean_sd(g["step_ms_mean"]),
            "Failed": int((g["status"] != "ok").sum()),
            "success_rate": k / n, "ci_low": lo, "ci_high": hi,
        })
        rows.append(row)
    order = {name: i for i, name in enumerate(TABLE_V_SCENARIOS)}
    rows.sort(key=lambda r: (order.get(r["scenario"], len(order)), str(r["scenario"])))
    return pd.DataFrame(rows)


def failure_kinds(record: dict[str, Any]) -> list[str]:
    """Every class a record's trial falls in (empty for a clean success)."""
    kinds = []
    status = record.get("status")
    if status != "ok":
        kinds.append({"timeout": "time-out (wall-time limit)",
                      "worker died": "worker died"}.get(record.get("failure", ""), "error"))
    for ev in record.get("collision_events") or ():
        # A contact SUMO alone reported has no kind, only SUMO's type of the other party.
        other = ev.get("other_kind") or ("person" if "ped" in str(ev.get("other_type", ""))
                                         .lower() else "vehicle")
        other = "pedestrian" if other == "person" else other
        where = "junction" if ev.get("in_junction") else "lane" if "in_junction" in ev else "?"
        kinds.append(f"collision with a {other} ({where})")
    for kind, count in (record.get("rule_violations_by_kind") or {}).items():
        if count:
            kinds.append(f"rule violation: {kind}")
    if status == "ok" and not record.get("reached_goal") and not record.get("collisions"):
        kinds.append(f"goal not reached: {record.get('end_reason')}")
    if record.get("solver_failures"):
        kinds.append("solver fallbacks")
    return list(dict.fromkeys(kinds))


def failure_classes(out: Path) -> pd.DataFrame:
    """Class, the number of trials in it, and one example trial's run folder and seed."""
    counts: dict[str, list[Any]] = {}
    for record in sorted(TrialStore(out).records().values(), key=lambda r: r["run_dir"]):
        for kind in failure_kinds(record):
            entry = counts.setdefault(kind, [0, record])
            entry[0] += 1
    rows = [{"Failure class": kind, "Trials": n,
             "Example": f"{ex['trial']['scenario']} / {ex['trial'].get('variant') or ''} / "
                        f"seed {ex['trial']['seed']}: runs/{ex['run_dir']}",
             "Detail": (ex.get("error") or "")[:120]}
            for kind, (n, ex) in sorted(counts.items(), key=lambda kv: (-kv[1][0], kv[0]))]
    return pd.DataFrame(rows, columns=["Failure class", "Trials", "Example", "Detail"])


SHOWN = ("scenario", "variant", *SWEPT, "Trials", "Success (%)", "95 % CI", "Safe (%)", "Col.",
         "TRV", "Travel Time (s)", "Step Time (ms)", "Failed")
REPORT_MD, REPORT_CSV = "report.md", "report.csv"


def write_report(out: Path, figures: bool = True) -> tuple[str, list[Path]]:
    """Write ``report.md``, ``report.csv`` and (with ``figures``) one figure per swept
    parameter into ``out``; returns the Markdown text and the files written."""
    from udmc_sumo.experiments.table import to_markdown

    frame = trials_frame(out)
    table = robustness_table(frame)
    from udmc_sumo.experiments.table import SCENARIO_NAMES

    shown = table[[c for c in SHOWN if c in table.columns]].rename(
        columns={"scenario": "Scenario", "variant": "Method"})
    shown["Scenario"] = shown["Scenario"].map(lambda s: SCENARIO_NAMES.get(s, s))
    failures = failure_classes(out)
    wall = frame["wall_s"].sum()
    text = "\n".join([
        f"# Sweep {out}", "",
        f"{len(frame)} trials ({int((frame['status'] != 'ok').sum())} failed to run), "
        f"{int(frame['success'].sum())} successes; {wall / 60:.1f} min of trial wall time.", "",
        "Success: goal reached, no collision, no rule violation (95 % CI: Wilson score). "
        "Safe: no collision, no rule violation (the paper's criterion; a trial that ran out of "
        "time behind a jam counts).", "",
        to_markdown(shown.astype(str)), "", "## Failures by class", "",
        to_markdown(failures.astype(str)) if len(failures) else "none", ""])
    written = [out / REPORT_MD, out / REPORT_CSV]
    (out / REPORT_MD).write_text(text, encoding="utf-8")
    table.to_csv(out / REPORT_CSV, index=False)
    if figures:
        from udmc_sumo.viz.sweep_figures import success_figures

        written += success_figures(table, swept_parameters(frame), out)
    return text, written
