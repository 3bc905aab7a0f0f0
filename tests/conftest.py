"""Shared pytest setup: make the checkout importable when the package is not installed."""

import sys
from pathlib import Path

# CI installs the package; a bare `pytest` from a checkout (no `pip install -e .`) should work too.
_ROOT = Path(__file__).resolve().parents[1]
if str(_ROOT) not in sys.path:
    sys.path.insert(0, str(_ROOT))
