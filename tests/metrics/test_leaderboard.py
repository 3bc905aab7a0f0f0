"""Leaderboard 1.0 scoring on synthetic infraction lists (no simulator)."""

from __future__ import annotations

import pytest

from udmc_sumo.metrics.leaderboard import (
    EndConditions,
    EndReason,
    Infraction,
    InfractionKind,
    RouteEndChecker,
    error_route,
    infraction_penalty,
    merge_repeated_collisions,
    off_route_stretches,
    route_completion,
    score_route,
    summarize,
)

K = InfractionKind


def inf(kind: InfractionKind, t: float = 1.0, other: str = "", distance_m: float = 0.0
        ) -> Infraction:
    return Infraction(kind, t, 10.0, 20.0, other=other, distance_m=distance_m)


@pytest.mark.parametrize(("kind", "factor"), [
    (K.COLLISION_PEDESTRIAN, 0.50), (K.COLLISION_VEHICLE, 0.60), (K.COLLISION_LAYOUT, 0.65),
    (K.RED_LIGHT, 0.70), (K.STOP_SIGN, 0.80)])
def test_each_infraction_has_its_leaderboard_factor(kind: InfractionKind, factor: float) -> None:
    assert infraction_penalty([inf(kind)]) == pytest.approx(factor)
    assert infraction_penalty([inf(kind), inf(kind, t=9.0)]) == pytest.approx(factor**2)


def test_penalty_is_the_product_over_events_and_off_route_has_no_factor() -> None:
    events = [inf(K.COLLISION_VEHICLE), inf(K.RED_LIGHT, 2.0), inf(K.RED_LIGHT, 3.0),
              inf(K.STOP_SIGN, 4.0), inf(K.OFF_ROUTE, 5.0, distance_m=12.0)]
    assert infraction_penalty(events) == pytest.approx(0.60 * 0.70 * 0.70 * 0.80)
    assert infraction_penalty([]) == 1.0


def test_route_completion_is_the_share_driven_and_100_at_the_goal() -> None:
    assert route_completion(50.0, 200.0) == pytest.approx(25.0)
    assert route_completion(-3.0, 200.0) == 0.0
    assert route_completion(250.0, 200.0) == 100.0
    assert route_completion(199.0, 200.0, reached_goal=True) == 100.0
    with pytest.raises(ValueError, match="route length"):
        route_completion(1.0, 0.0)


def test_off_route_distance_is_taken_off_the_completion() -> None:
    # 20 m of a 200 m route outside its lanes: 10 percentage points less, also at the goal.
    assert route_completion(100.0, 200.0, off_route_m=20.0) == pytest.approx(40.0)
    assert route_completion(0.0, 200.0, True, off_route_m=20.0) == pytest.approx(90.0)
    assert route_completion(10.0, 200.0, off_route_m=50.0) == 0.0
    s = score_route("r", 200.0, 200.0, EndReason.GOAL,
                    [inf(K.OFF_ROUTE, distance_m=8.0), inf(K.OFF_ROUTE, 9.0, distance_m=12.0)])
    assert s.route_completion == pytest.approx(90.0)
    assert s.infraction_penalty == 1.0


def test_off_route_stretches_measure_the_distance_driven_off_the_route() -> None:
    t = [0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0]
    xy = [(0.0, 0.0), (10.0, 0.0), (20.0, 0.0), (30.0, 0.0), (40.0, 0.0), (50.0, 0.0),
          (53.0, 4.0)]
    on = [True, False, False, True, True, False, False]
    a, b = off_route_stretches(t, xy, on)
    assert (a.kind, a.t, a.x, a.distance_m) == (K.OFF_ROUTE, 1.0, 10.0, 20.0)
    assert (b.t, b.x, b.distance_m) == (5.0, 50.0, pytest.approx(15.0))
    assert off_route_stretches(t, xy, [True] * 7) == []
    first = off_route_stretches(t[:2], xy[:2], [False, True])
    assert len(first) == 1 and first[0].distance_m == 0.0  # off at the first step only
    s = score_route("r", 350.0, 350.0, EndReason.GOAL, [a, b])
    assert s.route_completion == pytest.approx(90.0)
    with pytest.raises(ValueError, match="as many"):
        off_route_stretches(t, xy, on[:-1])


def test_driving_score_is_completion_times_penalty() -> None:
    s = score_route("r7", 400.0, 100.0, EndReason.BLOCKED,
                    [inf(K.COLLISION_PEDESTRIAN), inf(K.STOP_SIGN, 3.0)])
    assert s.route_completion == pytest.approx(25.0)
    assert s.infraction_penalty == pytest.approx(0.40)
    assert s.driving_score == pytest.approx(10.0)
    assert s.end_reason is EndReason.BLOCKED and not s.errored
    row = s.as_dict()
    assert row["end_reason"] == "blocked"
    assert row["infractions"][0]["kind"] == "collision_pedestrian"


def test_infraction_checks_its_fields() -> None:
    assert Infraction("red_light", 1.0, 0.0, 0.0).kind is K.RED_LIGHT
    with pytest.raises(ValueError):
        Infraction("speeding", 1.0, 0.0, 0.0)
    with pytest.raises(ValueError, match="off_route only"):
        Infraction(K.RED_LIGHT, 1.0, 0.0, 0.0, distance_m=3.0)
    with pytest.raises(ValueError, match="distance_m"):
        Infraction(K.OFF_ROUTE, 1.0, 0.0, 0.0, distance_m=-1.0)


def test_repeated_contact_with_one_actor_within_5_s_is_one_collision() -> None:
    events = [inf(K.COLLISION_VEHICLE, 1.0, "v1"), inf(K.COLLISION_VEHICLE, 3.0, "v1"),
              inf(K.COLLISION_VEHICLE, 3.5, "v2"), inf(K.COLLISION_VEHICLE, 6.5, "v1"),
              inf(K.RED_LIGHT, 2.0, "tls"), inf(K.RED_LIGHT, 2.5, "tls")]
    kept = merge_repeated_collisions(events)
    # v1 at 3.0 s is the contact of 1.0 s going on; at 6.5 s it is 5.5 s after the last kept
    # contact (3.5 s after the dropped one): the window runs from the last counted collision.
    assert [(i.kind, i.t, i.other) for i in kept] == [
        (K.COLLISION_VEHICLE, 1.0, "v1"), (K.RED_LIGHT, 2.0, "tls"), (K.RED_LIGHT, 2.5, "tls"),
        (K.COLLISION_VEHICLE, 3.5, "v2"), (K.COLLISION_VEHICLE, 6.5, "v1")]
    assert len(merge_repeated_collisions(events, window_s=6.0)) == 4
    assert len(merge_repeated_collisions(events, window_s=1.0)) == 6


def test_end_checker_goal_deviation_and_time_limit() -> None:
    checker = RouteEndChecker(length_m=100.0)
    assert checker.time_limit_s == pytest.approx(0.8 * 100.0 + 5.0)
    assert checker.check(0.0, 0.0, 0.0) is None
    assert checker.check(10.0, 50.0, 29.9) is None
    assert checker.check(10.05, 50.5, 30.1) is EndReason.ROUTE_DEVIATION
    assert RouteEndChecker(100.0).check(0.0, 99.6, 0.0) is EndReason.GOAL
    # Past 99 % of the route and within 10 m of its end (RouteCompletionTest).
    assert RouteEndChecker(100.0).check(0.0, 98.9, 0.0) is None
    assert RouteEndChecker(100.0).check(0.0, 99.0, 9.9) is EndReason.GOAL
    assert RouteEndChecker(100.0).check(0.0, 99.0, 10.0) is None  # 10.05 m from the end
    assert RouteEndChecker(2000.0).check(0.0, 1985.0, 0.0) is None  # 99.25 % but 15 m short
    assert RouteEndChecker(2000.0).check(0.0, 1991.0, 0.0) is EndReason.GOAL
    slow = RouteEndChecker(100.0)
    for k in range(86):  # 1 m/s: 85 m in the 85 s allowed
        assert slow.check(float(k), float(k), 0.0) is None
    assert slow.check(85.05, 85.05, 0.0) is EndReason.TIMEOUT


def test_end_checker_blocked_after_180_s_without_progress() -> None:
    checker = RouteEndChecker(length_m=1000.0)
    assert checker.check(0.0, 10.0, 0.0) is None
    # Jitter below min_progress_m and backing up are no progress.
    for t, s in ((60.0, 10.3), (120.0, 9.0), (179.9, 10.4)):
        assert checker.check(t, s, 0.0) is None
    assert checker.check(180.0, 10.2, 0.0) is EndReason.BLOCKED
    moving = RouteEndChecker(length_m=1000.0)
    assert moving.check(0.0, 10.0, 0.0) is None
    assert moving.check(100.0, 11.0, 0.0) is None  # progress restarts the clock
    assert moving.check(279.0, 11.0, 0.0) is None
    assert moving.check(280.0, 11.0, 0.0) is EndReason.BLOCKED


def test_end_checker_creeping_is_progress() -> None:
    checker = RouteEndChecker(length_m=1000.0)
    # 0.2 m/s in 0.05 s steps: 1 cm a step, never 0.5 m at once, 40 m in 200 s.
    for k in range(4001):
        assert checker.check(0.05 * k, 0.01 * k, 0.0) is None
    assert checker.best_progress_m == pytest.approx(40.0)


def test_end_conditions_are_validated() -> None:
    with pytest.raises(ValueError, match=r"EndConditions\.blocked_s"):
        EndConditions(blocked_s=0.0)
    with pytest.raises(ValueError, match=r"RouteEndChecker\.length_m"):
        RouteEndChecker(length_m=0.0)
    with pytest.raises(ValueError, match=r"EndConditions\.goal_share"):
        EndConditions(goal_share=1.5)


def test_summary_averages_and_errors_count_as_zero() -> None:
    scores = [
        score_route("a", 300.0, 300.0, EndReason.GOAL),  # DS 100
        score_route("b", 200.0, 100.0, EndReason.TIMEOUT, [inf(K.RED_LIGHT)]),  # 50 x 0.7 = 35
        error_route("c", 250.0, "RuntimeError: libsumo lost its connection"),
    ]
    assert scores[2].errored and scores[2].driving_score == 0.0
    summary = summarize(scores)
    assert summary.driving_score == pytest.approx((100.0 + 35.0 + 0.0) / 3)
    assert summary.route_completion == pytest.approx((100.0 + 50.0 + 0.0) / 3)
    assert summary.infraction_score == pytest.approx((1.0 + 0.7 + 0.0) / 3)
    assert (summary.n_routes, summary.n_errors) == (3, 1)
    assert set(summary.as_dict()) == {"driving_score", "route_completion", "infraction_score",
                                      "n_routes", "n_errors"}
    with pytest.raises(ValueError, match="at least one"):
        summarize([])
    with pytest.raises(ValueError, match="error_route"):
        score_route("d", 100.0, 0.0, EndReason.ERROR)
