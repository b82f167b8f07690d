"""Suite-wide fixtures: every test must leave no thread behind (a leaked bus notifier,
zenoh session or plant loop would otherwise hide in later tests); a test marked
``netns`` skips, saying why, where no private network namespace can be made.

Hypothesis runs the ``ci`` profile: derandomized (the same examples on every run and
every machine) and without an example database, so a run never replays what an earlier
one found. ``MORCA_HYPOTHESIS_PROFILE=explore`` (what ``scripts/fuzz`` sets) draws new
examples each run and keeps failures in ``.hypothesis/`` (docs/fuzzing.md)."""

from __future__ import annotations

import functools
import os
import threading
import time
from collections.abc import Iterator

import pytest
from hypothesis import settings

from vcan_sim.harness.netns import PrivateNetns, netns_unavailable

pytest.register_assert_rewrite("tests.support")  # their asserts report as the tests' do

HYPOTHESIS_PROFILE_ENV = "MORCA_HYPOTHESIS_PROFILE"
settings.register_profile("ci", derandomize=True, database=None, print_blob=True)
settings.register_profile("explore", print_blob=True)
settings.load_profile(os.environ.get(HYPOTHESIS_PROFILE_ENV, "ci"))

# Threads owned by libraries for the life of the process, not by a test.
_PROCESS_THREADS = ("pyo3", "zenoh", "tokio", "rx-", "tx-", "acc-", "net-", "app-")


def _test_threads() -> set[threading.Thread]:
    return {
        t
        for t in threading.enumerate()
        if t is not threading.main_thread() and not t.name.startswith(_PROCESS_THREADS)
    }


@pytest.fixture(autouse=True)
def no_leaked_threads() -> Iterator[None]:
    before = _test_threads()
    yield
    deadline = time.monotonic() + 5.0
    leaked = _test_threads() - before
    while leaked and time.monotonic() < deadline:
        for t in leaked:
            t.join(timeout=0.1)
        leaked = {t for t in leaked if t.is_alive()}
    assert not leaked, f"test leaked threads: {sorted(t.name for t in leaked)}"


@functools.cache
def _netns_problem() -> str | None:
    return netns_unavailable()


@pytest.fixture(autouse=True)
def netns_required(request: pytest.FixtureRequest) -> None:
    """Skip a test marked ``netns`` where a private network namespace cannot be made."""
    if request.node.get_closest_marker("netns") is not None:
        reason = _netns_problem()
        if reason is not None:
            pytest.skip(reason)


@pytest.fixture(scope="module")
def netns() -> Iterator[PrivateNetns]:
    """A private network namespace (lo with multicast) for ``udp_multicast`` tests; the
    test skips, saying why, where one cannot be made (not root, no ``unshare``)."""
    reason = _netns_problem()
    if reason is not None:
        pytest.skip(reason)
    namespace = PrivateNetns()
    try:
        yield namespace
    finally:
        namespace.close()
