"""Driving metrics of an episode: collisions, rule violations, impolite behaviour, TTC, timing,
comfort (``episode_metrics.EpisodeMetrics``), from Observations, Commands and SUMO facts."""
