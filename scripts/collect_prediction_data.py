"""Collect motion-prediction windows (15 history + 10 future states) from SUMO runs.

Each run drives one network for ``--duration`` seconds at 0.05 s with random vehicle traffic and
random pedestrians, all seeded, and records every vehicle and person at every step exactly as the
controller's ``Observer`` does (centre = front bumper - L/2 along the heading, yaw in radians from
+x wrapped with exact pi, world-frame velocity ``speed * (cos yaw, sin yaw)``). Tracks are cut
into windows of 25 consecutive rows (no gap between history and future), one every ``--stride``
steps. Stationary windows are kept and flagged (``stationary``), so they can be reported apart.

Vehicles are drawn from ``VEHICLE_TYPES`` (Krauss, IDM and EIDM car following, driver imperfection,
a spread of desired speeds, long vehicles; an additional file every run loads), and runs with odd
seeds use SUMO's sublane model (continuous lateral motion in lane changes).

Splits (a network-and-seed pair is in exactly one):

* ``train``: the built-in networks (ml_acc, roundabout, sig_inter, mix_t_u) and CARLA Town01 and
  Town04, seeds 0-3.
* ``test``: unseen maps, CARLA Town03 and Town10HD, seeds 100 and 101 (``group = "unseen_map"``),
  and the training networks with the unseen seed 100 (``group = "unseen_seed"``).

Output (outside git): ``OUT/runs/<network>_s<seed>.npz`` per run and ``OUT/train.npz``,
``OUT/test.npz`` merged, each with ``windows (N, 25, 5)``, ``kind (N,)`` (0 vehicle,
1 pedestrian), ``stationary (N,)``, ``network (N,)``, ``seed (N,)``, ``group (N,)``,
``agent (N,)`` (track number within its run) and ``start (N,)`` (first step).

    python scripts/collect_prediction_data.py --jobs 1 --duration 120   # the model's data, ~3 min
    python scripts/collect_prediction_data.py --only Town01 --seeds 0 --duration 60
"""

from __future__ import annotations

import argparse
import logging
import math
import multiprocessing as mp
import os
import sys
import time
import zlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

_ROOT = Path(__file__).resolve().parents[1]
if str(_ROOT) not in sys.path:
    sys.path.insert(0, str(_ROOT))

from udmc_sumo.maps.network import RoadNetwork  # noqa: E402
from udmc_sumo.maps.opendrive.convert import convert  # noqa: E402
from udmc_sumo.prediction.data import is_stationary, windows_from_track  # noqa: E402
from udmc_sumo.resources import builtin_dir, cache_dir, data_dirs  # noqa: E402
from udmc_sumo.sim.convert import centre_from_front, yaw_from_sumo  # noqa: E402
from udmc_sumo.sim.session import SessionConfig, SumoSession  # noqa: E402

log = logging.getLogger("collect")

BUILTIN = ("ml_acc", "roundabout", "sig_inter", "mix_t_u")
CARLA_TRAIN = ("Town01", "Town04")
CARLA_TEST = ("Town03", "Town10HD")
TRAIN_SEEDS = (0, 1, 2, 3)
TEST_SEEDS_UNSEEN_MAP = (100, 101)
TEST_SEEDS_UNSEEN_SEED = (100,)

# Agents kept on each network: enough for interactions (queues, junction conflicts, crossings)
# without gridlock (teleporting is off in the project's SUMO settings).
DENSITY: dict[str, tuple[int, int]] = {
    "ml_acc": (18, 0), "roundabout": (22, 0), "sig_inter": (24, 0), "mix_t_u": (8, 12),
    "Town01": (50, 40), "Town03": (70, 40), "Town04": (90, 40), "Town10HD": (55, 40),
}

# Vehicle types: SUMO's default car (what the scenarios' traffic uses) and varied behaviour, so
# the model learns from more than one idealised driver: the car-following models Krauss, IDM and
# EIDM, driver imperfection (sigma), a spread of desired speeds (speedDev) and longer vehicles.
# (id, weight, vType attributes); written to an additional file that every run loads.
VEHICLE_TYPES: tuple[tuple[str, float, dict[str, str]], ...] = (
    ("pred_default", 0.25, {}),
    ("pred_krauss_brisk", 0.12, {"accel": "3.5", "decel": "6.0", "sigma": "0.2",
                                 "speedFactor": "normc(1.1,0.15,0.7,1.5)"}),
    ("pred_krauss_erratic", 0.12, {"accel": "2.2", "decel": "4.0", "sigma": "0.9",
                                   "speedFactor": "normc(0.95,0.2,0.6,1.4)"}),
    ("pred_idm", 0.18, {"carFollowModel": "IDM", "accel": "1.8", "decel": "3.5", "tau": "1.2",
                        "speedFactor": "normc(1.0,0.15,0.7,1.4)"}),
    ("pred_eidm", 0.18, {"carFollowModel": "EIDM", "accel": "2.4", "decel": "4.5", "tau": "1.0",
                         "speedFactor": "normc(1.0,0.15,0.7,1.4)"}),
    ("pred_long", 0.15, {"accel": "1.5", "decel": "4.0", "length": "7.5",
                         "speedFactor": "normc(0.85,0.1,0.6,1.2)"}),
)
SUBLANE_RESOLUTION = 0.8
"""``--lateral-resolution`` [m] of the runs with odd seeds: SUMO's sublane model, whose lane
changes are continuous lateral motion (about 1 m/s) instead of a jump between lanes."""
_STUCK_REMOVE_S = 60.0  # [s] a vehicle standing this long is removed (gridlock guard)
_MIN_TRIP_M = 80.0  # [m]


@dataclass(frozen=True)
class Run:
    split: str
    group: str
    network: str
    xodr: str
    seed: int
    vehicles: int
    persons: int
    duration: float
    stride: int


def _carla_map(name: str) -> Path | None:
    for d in data_dirs():
        p = d / "carla" / f"{name}.xodr"
        if p.is_file():
            return p
    return None


def plan_runs(duration: float, stride: int, only: set[str] | None,
              seeds: tuple[int, ...] | None) -> list[Run]:
    runs: list[Run] = []

    def add(split: str, group: str, name: str, path: Path | None, run_seeds: tuple[int, ...]):
        if only is not None and name not in only:
            return
        if path is None:
            log.warning("skipping %s: not found (looked for carla/%s.xodr in %s)", name, name,
                        [str(d) for d in data_dirs()])
            return
        nv, np_ = DENSITY[name]
        for s in seeds if seeds is not None else run_seeds:
            runs.append(Run(split, group, name, str(path), s, nv, np_, duration, stride))

    nets = builtin_dir("networks")
    for name in BUILTIN:
        add("train", "train", name, nets / f"{name}.xodr", TRAIN_SEEDS)
    for name in CARLA_TRAIN:
        add("train", "train", name, _carla_map(name), TRAIN_SEEDS)
    for name in CARLA_TEST:
        add("test", "unseen_map", name, _carla_map(name), TEST_SEEDS_UNSEEN_MAP)
    for name in (*BUILTIN, *CARLA_TRAIN):
        add("test", "unseen_seed", name, nets / f"{name}.xodr" if name in BUILTIN
            else _carla_map(name), TEST_SEEDS_UNSEEN_SEED)
    return runs


# ---------------------------------------------------------------------------------------------
class _World:
    """Random traffic and pedestrians on one network, driven through the project's session."""

    def __init__(self, session: SumoSession, network: RoadNetwork, run: Run) -> None:
        self.session, self.network, self.run = session, network, run
        # One generator per (network, seed): runs of different networks never share draws.
        self.rng = np.random.default_rng([run.seed, zlib.crc32(run.network.encode())])
        self.car_edges = sorted({ln.edge_id for ln in network.lanes.values()
                                 if not ln.is_internal and ln.allows("passenger")})
        self.walk_lanes = sorted(ln.id for ln in network.lanes.values()
                                 if not ln.is_internal and ln.allows("pedestrian")
                                 and not ln.allows("passenger") and ln.length > 5.0)
        net = network.sumolib_net
        self.reachable: dict[str, list[str]] = {}
        self._net = net
        self.type_ids = [t for t, _w, _a in VEHICLE_TYPES]
        w = np.array([w for _t, w, _a in VEHICLE_TYPES])
        self.type_p = w / w.sum()
        self.n_veh = 0
        self.n_ped = 0
        self.still_since: dict[str, float] = {}

    def _dests(self, edge: str) -> list[str]:
        if edge not in self.reachable:
            reached = self._net.getReachable(self._net.getEdge(edge), vclass="passenger")
            self.reachable[edge] = sorted(e.getID() for e in reached
                                          if not e.isSpecial() and e.allows("passenger"))
        return self.reachable[edge]

    def top_up(self, max_new: int) -> None:
        api = self.session.api
        active = len(api.vehicle.getIDList()) + len(api.simulation.getPendingVehicles())
        for _ in range(min(max_new, self.run.vehicles - active)):
            self._add_vehicle()
        if self.walk_lanes:
            for _ in range(min(max_new, self.run.persons - len(api.person.getIDList()))):
                self._add_person()

    def _add_vehicle(self) -> None:
        api = self.session.api
        for _attempt in range(10):
            origin = self.car_edges[int(self.rng.integers(len(self.car_edges)))]
            dests = self._dests(origin)
            if not dests:
                continue
            dest = dests[int(self.rng.integers(len(dests)))]
            found = api.simulation.findRoute(origin, dest, vType="DEFAULT_VEHTYPE")
            if not found.edges or found.length < _MIN_TRIP_M:
                continue
            vid = f"v{self.n_veh}"
            self.n_veh += 1
            api.route.add(f"r_{vid}", list(found.edges))
            type_id = self.type_ids[int(self.rng.choice(len(self.type_ids), p=self.type_p))]
            api.vehicle.add(vid, f"r_{vid}", typeID=type_id, depart="now", departLane="best",
                            departPos="random_free",
                            departSpeed=str(self.rng.choice(["max", "random", "0"])))
            return

    def _add_person(self) -> None:
        api = self.session.api
        for _attempt in range(10):
            a, b = (self.walk_lanes[int(i)] for i in self.rng.integers(len(self.walk_lanes),
                                                                       size=2))
            la, lb = self.network.lanes[a], self.network.lanes[b]
            if la.edge_id == lb.edge_id:
                continue
            pa = float(self.rng.uniform(0.5, la.length - 0.5))
            pb = float(self.rng.uniform(0.5, lb.length - 0.5))
            try:
                stages = api.simulation.findIntermodalRoute(la.edge_id, lb.edge_id,
                                                            departPos=pa, arrivalPos=pb)
            except Exception:  # libsumo raises its own TraCIException for no route
                continue
            walk = [e for st in stages for e in st.edges]
            if len(walk) < 2 or sum(st.length for st in stages) < 30.0:
                continue
            pid = f"p{self.n_ped}"
            self.n_ped += 1
            api.person.add(pid, la.edge_id, pa, depart=self.session.time)
            api.person.appendWalkingStage(pid, walk, pb,
                                          speed=float(self.rng.uniform(0.9, 1.7)))
            return

    def remove_stuck(self, speeds: dict[str, float]) -> None:
        api, now = self.session.api, self.session.time
        for vid, v in speeds.items():
            if v > 0.1:
                self.still_since.pop(vid, None)
            elif now - self.still_since.setdefault(vid, now) > _STUCK_REMOVE_S:
                api.vehicle.remove(vid)
                self.still_since.pop(vid, None)


def _state(fx: float, fy: float, angle: float, speed: float, length: float) -> list[float]:
    # The same conversion as udmc_sumo.sim.observe.Observer: the predictor sees these rows.
    yaw = yaw_from_sumo(angle)
    x, y = centre_from_front(fx, fy, yaw, length)
    return [x, y, yaw, speed * math.cos(yaw), speed * math.sin(yaw)]


def write_vtypes(out_dir: Path) -> Path:
    """The additional file with ``VEHICLE_TYPES`` (written once, the same for every run)."""
    path = out_dir / "vtypes.add.xml"
    lines = ["<additional>"]
    for type_id, _w, attrs in VEHICLE_TYPES:
        extra = "".join(f' {k}="{v}"' for k, v in attrs.items())
        lines.append(f'    <vType id="{type_id}" vClass="passenger"{extra}/>')
    lines.append("</additional>")
    text = "\n".join(lines) + "\n"
    if not path.is_file() or path.read_text() != text:
        out_dir.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(".tmp")
        tmp.write_text(text)
        os.replace(tmp, path)
    return path


def collect_run(run: Run, out_dir: Path) -> Path:
    out = out_dir / "runs" / f"{run.network}_s{run.seed}.npz"
    t0 = time.perf_counter()
    net_file = convert(Path(run.xodr))
    network = RoadNetwork.load(net_file)
    extra: tuple[str, ...] = ()
    if run.seed % 2 == 1:
        extra += ("--lateral-resolution", f"{SUBLANE_RESOLUTION:g}")
    config = SessionConfig(net_file=net_file, step_length=0.05, seed=run.seed, extra_args=extra,
                           additional_files=(write_vtypes(out_dir),))
    steps = round(run.duration / config.step_length)
    tracks: dict[tuple[int, str], list[list[float]]] = {}
    first: dict[tuple[int, str], int] = {}
    lengths: dict[tuple[int, str], float] = {}
    with SumoSession(config) as session:
        api = session.api
        world = _World(session, network, run)
        world.top_up(max_new=10**6)
        for k in range(steps):
            session.step()
            speeds: dict[str, float] = {}
            for vid in api.vehicle.getIDList():
                key = (0, vid)
                if key not in lengths:
                    lengths[key] = api.vehicle.getLength(vid)
                    first[key] = k
                fx, fy = api.vehicle.getPosition(vid)
                speed = api.vehicle.getSpeed(vid)
                speeds[vid] = speed
                tracks.setdefault(key, []).append(
                    _state(fx, fy, api.vehicle.getAngle(vid), speed, lengths[key]))
            for pid in api.person.getIDList():
                key = (1, pid)
                if key not in lengths:
                    lengths[key] = api.person.getLength(pid)
                    first[key] = k
                fx, fy = api.person.getPosition(pid)
                tracks.setdefault(key, []).append(
                    _state(fx, fy, api.person.getAngle(pid), api.person.getSpeed(pid),
                           lengths[key]))
            world.remove_stuck(speeds)
            if k % 20 == 19:
                world.top_up(max_new=4)
    windows, kind, agent, start = [], [], [], []
    for i, (key, rows) in enumerate(sorted(tracks.items())):
        w = windows_from_track(np.asarray(rows), run.stride)
        if len(w) == 0:
            continue
        windows.append(w)
        kind.append(np.full(len(w), key[0], dtype=np.int8))
        agent.append(np.full(len(w), i, dtype=np.int32))
        start.append(first[key] + run.stride * np.arange(len(w), dtype=np.int32))
    W = np.concatenate(windows) if windows else np.zeros((0, 25, 5))
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_suffix(".tmp.npz")
    np.savez_compressed(
        tmp, windows=W, kind=np.concatenate(kind) if kind else np.zeros(0, np.int8),
        agent=np.concatenate(agent) if agent else np.zeros(0, np.int32),
        start=np.concatenate(start) if start else np.zeros(0, np.int32),
        stationary=is_stationary(W), network=np.array(run.network), seed=np.array(run.seed),
        split=np.array(run.split), group=np.array(run.group),
        n_tracks=np.array([sum(1 for k in tracks if k[0] == 0), sum(1 for k in tracks
                                                                     if k[0] == 1)]),
    )
    os.replace(tmp, out)
    n_ped = int((np.concatenate(kind) == 1).sum()) if kind else 0
    print(f"{run.network:>10} seed {run.seed:>3} ({run.split}): {len(W) - n_ped:6d} vehicle and "
          f"{n_ped:6d} pedestrian windows from {len(tracks)} tracks in "
          f"{time.perf_counter() - t0:.0f} s", flush=True)
    return out


def _worker(args: tuple[Run, Path]) -> Path:
    logging.basicConfig(level=logging.WARNING)
    return collect_run(*args)


def merge(out_dir: Path, runs: list[Run]) -> None:
    for split in ("train", "test"):
        parts = [np.load(out_dir / "runs" / f"{r.network}_s{r.seed}.npz")
                 for r in runs if r.split == split]
        if not parts:
            continue
        cols: dict[str, list[np.ndarray]] = {k: [] for k in (
            "windows", "kind", "stationary", "agent", "start", "network", "seed", "group")}
        for p in parts:
            n = len(p["windows"])
            for k in ("windows", "kind", "stationary", "agent", "start"):
                cols[k].append(p[k])
            cols["network"].append(np.full(n, str(p["network"]), dtype="U16"))
            cols["seed"].append(np.full(n, int(p["seed"]), dtype=np.int32))
            cols["group"].append(np.full(n, str(p["group"]), dtype="U16"))
        merged = {k: np.concatenate(v) for k, v in cols.items()}
        path = out_dir / f"{split}.npz"
        np.savez_compressed(path, **merged)
        kinds = merged["kind"]
        st = merged["stationary"]
        for code, label in ((0, "vehicle"), (1, "pedestrian")):
            sel = kinds == code
            print(f"{split:>5} {label:>10}: {int(sel.sum()):7d} windows, "
                  f"{int((sel & st).sum()):6d} stationary, {int((sel & ~st).sum()):7d} moving")
        print(f"wrote {path}")


def default_out() -> Path:
    return cache_dir("prediction")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=default_out(), help="output folder")
    ap.add_argument("--duration", type=float, default=240.0, help="seconds per run")
    ap.add_argument("--stride", type=int, default=10, help="steps between window starts")
    ap.add_argument("--jobs", type=int, default=2, help="parallel SUMO processes")
    ap.add_argument("--only", nargs="*", help="network names to run (default all)")
    ap.add_argument("--seeds", type=int, nargs="*", help="override the seeds of every network")
    ap.add_argument("--no-merge", action="store_true", help="do not write train/test.npz")
    args = ap.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    runs = plan_runs(args.duration, args.stride, set(args.only) if args.only else None,
                     tuple(args.seeds) if args.seeds else None)
    # Convert each map once up front, so parallel workers do not race on the cache.
    for xodr in sorted({r.xodr for r in runs}):
        convert(Path(xodr))
    write_vtypes(args.out)
    print(f"{len(runs)} runs of {args.duration:g} s into {args.out}", flush=True)
    # libsumo holds one simulation per process: every run gets a fresh one.
    ctx = mp.get_context("spawn")
    with ctx.Pool(args.jobs, maxtasksperchild=1) as pool:
        pool.map(_worker, [(r, args.out) for r in runs], chunksize=1)
    if not args.no_merge and not args.seeds and not args.only:
        merge(args.out, runs)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
