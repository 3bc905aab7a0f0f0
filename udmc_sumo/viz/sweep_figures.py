"""A sweep's success rate against each swept parameter, one line per scenario and variant, with
the 95 % Wilson interval as error bars (``experiments.sweep_report.robustness_table``)."""

from __future__ import annotations

from pathlib import Path

import pandas as pd


def success_figures(table: pd.DataFrame, parameters: list[str], out: Path) -> list[Path]:
    """One ``success_vs_PARAM.png`` per swept parameter in ``out``; the files written."""
    if not parameters:
        return []
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    written = []
    for param in parameters:
        others = [p for p in parameters if p != param]
        fig, ax = plt.subplots(figsize=(6.0, 4.0))
        for key, g in table.groupby(["scenario", "variant", *others], sort=True, dropna=False):
            g = g.sort_values(param)
            rate = 100 * g["success_rate"]
            err = [rate - 100 * g["ci_low"], 100 * g["ci_high"] - rate]
            label = " / ".join(str(k) for k in key[:2]) + "".join(
                f", {p}={v}" for p, v in zip(others, key[2:], strict=True))
            ax.errorbar(g[param], rate, yerr=err, marker="o", capsize=3, label=label)
        ax.set_xlabel(param)
        ax.set_ylabel("success (%)")
        ax.set_ylim(0, 105)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
        fig.tight_layout()
        path = out / f"success_vs_{param}.png"
        fig.savefig(path, dpi=120)
        plt.close(fig)
        written.append(path)
    return written
