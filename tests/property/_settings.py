"""One Hypothesis profile for the property tests: seeded (``derandomize``: the same examples in
every run, so CI is deterministic), no per-example deadline (a CI machine shared by several jobs),
no example database, a small ``max_examples`` per test so that the whole folder takes well under
40 s. ``ROUGHSENSE_PROPERTY_SCALE=k`` multiplies every test's examples (``make fuzz`` style runs by
hand; CI never sets it)."""

from __future__ import annotations

import os

from hypothesis import HealthCheck, settings

SCALE = max(1, int(os.environ.get("ROUGHSENSE_PROPERTY_SCALE", "1")))


def bounded(max_examples: int) -> settings:
    return settings(
        max_examples=max_examples * SCALE,
        derandomize=True,
        deadline=None,
        database=None,
        suppress_health_check=[
            HealthCheck.function_scoped_fixture,
            HealthCheck.too_slow,
            HealthCheck.data_too_large,
        ],
        print_blob=True,
    )
