"""The junction approach lane lock (``control.rules.junction_approach``)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from udmc_testing import DATA, EGO, carla_town_missing

from udmc_sumo.control.rules.junction_approach import JunctionApproachConfig, lock_approach
from udmc_sumo.drivers import make_driver
from udmc_sumo.experiments.episode import load_network, run_episode
from udmc_sumo.maps.lane_lines import LineKind
from udmc_sumo.maps.reference_path import ReferencePath
from udmc_sumo.scenario import load_scenario

CONFIG = JunctionApproachConfig()
CR, NR = int(LineKind.CROSSABLE), int(LineKind.NON_CROSSABLE)


@pytest.fixture(scope="module")
def path() -> ReferencePath:
    """sig_inter's path: straight up the south arm, then a left turn through the crossing."""
    network = load_network(load_scenario("sig_inter"))
    start, heading, goal = EGO["sig_inter"]
    return ReferencePath.from_route(network, network.route(start, goal, start_heading=heading))


def steps_before(path: ReferencePath, metres: float) -> np.ndarray:
    entry = next(a for a, _, _ in path.junction_spans)
    return np.linspace(entry - metres, entry - metres + 4.0, 10)


KIND = np.tile([NR, CR, NR, 0], (10, 1))


def test_crossable_lines_lock_before_a_bend(path) -> None:
    out = lock_approach(path, steps_before(path, 20.0), KIND, 0.0, 1.75, CONFIG)
    assert (out == np.tile([NR, NR, NR, 0], (10, 1))).all()
    assert (KIND[:, 1] == CR).all()  # the input is not changed


def test_lines_stay_as_painted_far_away_straight_on_or_out_of_lane(path) -> None:
    far = steps_before(path, CONFIG.distance + 10.0)
    assert (lock_approach(path, far, KIND, 0.0, 1.75, CONFIG) == KIND).all()
    straight = JunctionApproachConfig(min_bend=math.pi)  # no junction bends that much
    near = steps_before(path, 20.0)
    assert (lock_approach(path, near, KIND, 0.0, 1.75, straight) == KIND).all()
    assert (lock_approach(path, near, KIND, 2.0, 1.75, CONFIG) == KIND).all()  # may come back


def test_behind_a_moving_leader_every_junction_locks(path) -> None:
    straight = JunctionApproachConfig(min_bend=math.pi)  # no junction bends that much
    near = steps_before(path, 20.0)
    locked = np.tile([NR, NR, NR, 0], (10, 1))
    assert (lock_approach(path, near, KIND, 0.0, 1.75, straight, leader_speed=3.0)
            == locked).all()
    # A standing leader may still be passed (Town03's Multi-lane ACC), and without a leader
    # only bends lock.
    for speed in (0.0, None):
        assert (lock_approach(path, near, KIND, 0.0, 1.75, straight, leader_speed=speed)
                == KIND).all()


@pytest.mark.slow
@pytest.mark.skipif(carla_town_missing("Town10HD") is not None,
                    reason=str(carla_town_missing("Town10HD")))
def test_the_ego_does_not_pass_a_slow_car_just_before_a_bend() -> None:
    result = run_episode(load_scenario(DATA / "town10hd_pass_before_bend.toml"),
                         make_driver("udmc"))
    s, steps = result.summary, result.steps
    assert s["collisions"] == 0, s["events"]
    assert "-18_3" not in set(steps["lane_id"])  # it kept its lane behind the car
    # It drove up to the junction (there, since the lane-change gap rule let a fast car by
    # first, it queues behind that car, which SUMO keeps standing at the junction's entry).
    assert steps["progress_m"].max() > 130.0
