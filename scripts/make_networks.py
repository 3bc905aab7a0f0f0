"""Generate the hand-designed OpenDRIVE networks used by the udmc-sumo scenarios.

Run ``python scripts/make_networks.py`` from the repository root; it (re)writes

* ``networks/ml_acc.xodr``      multi-lane road ending at a T-section,
* ``networks/roundabout.xodr``  two-lane roundabout with four arms,
* ``networks/sig_inter.xodr``   signalised four-way crossing with left-turn lanes,
* ``networks/mix_t_u.xodr``     T-junction with sidewalks and crosswalks, then a U-turn.

Conventions (see networks/README.md): right-hand traffic, lane width 3.5 m, the
OpenDRIVE frame is the map frame (the project converts with
``--offset.disable-normalization``), plan views use only lines and arcs.  The output
is fully deterministic (no timestamps, fixed number formatting).

Each network's design is one module of ``scripts/netgen/`` (``ml_acc.py``, ``roundabout.py``,
``sig_inter.py``, ``mix_t_u.py``, each with ``build()``), made of the pieces listed in
``netgen/__init__.py``; ``netgen/odr.py`` writes them.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from netgen import mix_t_u, ml_acc, odr, roundabout, sig_inter

BUILDERS = {
    "ml_acc": ml_acc.build,
    "roundabout": roundabout.build,
    "sig_inter": sig_inter.build,
    "mix_t_u": mix_t_u.build,
}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--out-dir",
        type=Path,
        default=Path(__file__).resolve().parent.parent / "networks",
        help="where to write the .xodr files (default: the repository's networks/)",
    )
    out_dir = parser.parse_args().out_dir
    for name, build in BUILDERS.items():
        path = out_dir / f"{name}.xodr"
        odr.write(build(), path)
        print(f"wrote {path}")


if __name__ == "__main__":
    main()
