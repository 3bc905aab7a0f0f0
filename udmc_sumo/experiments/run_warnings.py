"""Warnings of one run, kept for its summary: every WARNING the package logs while it runs."""

from __future__ import annotations

import contextlib
import logging
from collections.abc import Iterator

PACKAGE_LOGGER = "udmc_sumo"


class _Collector(logging.Handler):
    def __init__(self, messages: list[str]) -> None:
        super().__init__(logging.WARNING)
        self.messages = messages

    def emit(self, record: logging.LogRecord) -> None:
        message = record.getMessage()
        if message not in self.messages:  # a warning repeated every step is one warning
            self.messages.append(message)


@contextlib.contextmanager
def collect_warnings() -> Iterator[list[str]]:
    """The package's warnings logged inside this block, in order, each once."""
    messages: list[str] = []
    handler = _Collector(messages)
    logger = logging.getLogger(PACKAGE_LOGGER)
    logger.addHandler(handler)
    try:
        yield messages
    finally:
        logger.removeHandler(handler)
