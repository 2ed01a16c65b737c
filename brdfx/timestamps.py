"""Timestamps in every document brdfx writes: RFC 3339, UTC, whole seconds, ``Z`` suffix."""

from __future__ import annotations

from datetime import datetime, timezone


def utc_now() -> str:
    """The current time, e.g. ``2026-12-15T07:16:05Z``."""
    return datetime.now(timezone.utc).replace(microsecond=0).strftime("%Y-%m-%dT%H:%M:%SZ")
