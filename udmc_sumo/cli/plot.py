"""``udmc-sumo plot RUN`` (the overview figure) and ``udmc-sumo animate RUN`` (the replay)."""

from __future__ import annotations

import argparse
import math
from pathlib import Path
from typing import Any

from udmc_sumo.cli.common import UsageError, add_verbose, integer_arg, number_arg

_SECONDS = number_arg(low=0, what="a number of seconds")




def add_parser(sub: Any) -> None:
    plot = sub.add_parser("plot", help="draw a run's overview figure (RUN/overview.png)",
                          description="Draw the map with the ego's path and events, and the "
                                      "signals against time, into RUN/overview.png.")
    plot.add_argument("run", type=Path, metavar="RUN", help="a run folder")
    add_verbose(plot)
    plot.set_defaults(func=plot_command)
    anim = sub.add_parser("animate", help="render a run's bird's-eye replay (RUN/replay.gif)",
                          description="Render the run from above into RUN/replay.gif (and "
                                      "replay.mp4 when ffmpeg is installed).")
    anim.add_argument("run", type=Path, metavar="RUN", help="a run folder")
    anim.add_argument("--from", dest="t_from", type=_SECONDS, default=0.0, metavar="S",
                      help="start at S seconds (default 0)")
    anim.add_argument("--to", dest="t_to", type=_SECONDS, default=math.inf, metavar="S",
                      help="end at S seconds (default: the end of the run)")
    anim.add_argument("--follow", action="store_true", help="keep the camera on the ego")
    anim.add_argument("--stride", type=integer_arg(1), default=2, metavar="N",
                      help="every N-th step is a frame, played in real time (default 2)")
    add_verbose(anim)
    anim.set_defaults(func=animate_command)


def make_plots(run: Path) -> list[Path]:
    """The overview and the whole replay of ``run``, the camera on the ego (the plan and the
    predictions span metres: a view of the whole path would not show them); UsageError (one
    line) for a bad folder."""
    from udmc_sumo.viz.overview import write_overview
    from udmc_sumo.viz.replay import ReplayConfig, write_replay
    from udmc_sumo.viz.run_data import RunDataError

    try:
        return [write_overview(run), *write_replay(run, ReplayConfig(follow=True))]
    except RunDataError as exc:
        raise UsageError(str(exc)) from None


def plot_command(args: argparse.Namespace) -> int:
    from udmc_sumo.viz.overview import write_overview
    from udmc_sumo.viz.run_data import RunDataError

    try:
        path = write_overview(args.run)
    except RunDataError as exc:
        raise UsageError(str(exc)) from None
    print(f"wrote {path}")
    return 0


def animate_command(args: argparse.Namespace) -> int:
    from udmc_sumo.viz.replay import ReplayConfig, write_replay
    from udmc_sumo.viz.run_data import RunDataError

    try:
        config = ReplayConfig(t_from=args.t_from, t_to=args.t_to, follow=args.follow,
                              stride=args.stride)
        paths = write_replay(args.run, config)
    except (RunDataError, ValueError) as exc:
        raise UsageError(str(exc)) from None
    print("wrote " + ", ".join(str(p) for p in paths))
    return 0
