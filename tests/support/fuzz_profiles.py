"""How many examples the fuzz tests run: bounded in CI, as many as asked for on demand.

Every ``tests/*/test_fuzz_*.py`` test takes its hypothesis settings from ``fuzz`` below,
with the example count it runs by default (sized so that the whole fuzz set stays near
a minute on a shared 2-core machine). ``MORCA_FUZZ_EXAMPLES=N`` (what ``scripts/fuzz
--examples N`` sets) makes every fuzz test run N examples instead; ``docs/fuzzing.md``
explains the targets and what was found.

The settings are applied per test on top of the loaded profile (``tests/conftest.py``:
``ci``, derandomized, in the suite; ``explore`` under ``scripts/fuzz``).

>>> fuzz(50, io=True).deadline is None
True
"""

from __future__ import annotations

import datetime
import os

from hypothesis import HealthCheck, settings

EXAMPLES_ENV = "MORCA_FUZZ_EXAMPLES"
"""Environment variable: run every fuzz test with this many examples (a positive int)."""

_PURE_DEADLINE = datetime.timedelta(seconds=2)
"""Per example, for targets without I/O: far above their cost (microseconds to a few
milliseconds) so a loaded machine never trips it, low enough to flag a runaway input."""


def examples(ci_examples: int) -> int:
    """``ci_examples``, or the count from ``MORCA_FUZZ_EXAMPLES`` when that is set."""
    raw = os.environ.get(EXAMPLES_ENV, "").strip()
    if not raw:
        return ci_examples
    try:
        count = int(raw)
    except ValueError:
        raise ValueError(f"{EXAMPLES_ENV}={raw!r}: expected a positive integer") from None
    if count < 1:
        raise ValueError(f"{EXAMPLES_ENV}={raw!r}: expected a positive integer")
    return count


def fuzz(ci_examples: int, *, io: bool = False) -> settings:
    """Hypothesis settings for one fuzz test.

    ``io`` marks a test that opens sockets, buses or files per example: no deadline
    (the machine is shared, I/O latency varies 2x) and no ``too_slow`` health check
    (generating the input is quick; running it is what takes the time).
    Failures print a ``@reproduce_failure`` blob, so a CI failure can be replayed.
    """
    suppressed = [HealthCheck.too_slow] if io else []
    return settings(
        max_examples=examples(ci_examples),
        deadline=None if io else _PURE_DEADLINE,
        suppress_health_check=suppressed,
        print_blob=True,
    )
