"""Rule-based baselines of the paper's Table III behind the ``Driver`` protocol: ``fsm`` (a
hierarchical state machine with PID trackers) and ``rss`` (the same with RSS's safe distances).
Neither imports casadi: they reuse only the pure parts of ``control``'s rules."""
