"""What produced a run, for its ``summary.json``: the Driver's variant and resolved options, and
content hashes of the scenario file and the network file (the project version is recorded
beside them), so that runs of different variants or inputs are never mixed in one table row."""

from __future__ import annotations

import hashlib
from pathlib import Path
from typing import Any

from udmc_sumo.driver import Driver
from udmc_sumo.drivers.variants import resolved_options, variant_label
from udmc_sumo.scenario import Scenario


def file_sha256(path: Path) -> str | None:
    """SHA-256 of the file's bytes (hex), ``None`` when it cannot be read."""
    try:
        return hashlib.sha256(Path(path).read_bytes()).hexdigest()
    except OSError:
        return None


def provenance(scenario: Scenario, driver: Driver) -> dict[str, Any]:
    """``variant``, ``driver_options``, ``scenario_sha256`` and ``network_sha256``."""
    return {
        "variant": variant_label(driver.name, getattr(driver, "options", {}) or {}),
        "driver_options": resolved_options(driver),
        "scenario_sha256": file_sha256(scenario.source),
        "network_sha256": file_sha256(scenario.network),
    }
