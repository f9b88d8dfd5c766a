"""Rules for the whole test run (tests/ and conformance_tests/).

On CI (``CI=true``, as .ci/run sets it) no test may skip: the optional tools the picture,
window, speech and bridge tests need are installed there, so a skip means an install failed or
a check silently stopped running. A skip is then reported as a failure with its reason.
Locally, tests still skip with their reason where a tool is absent.
"""

from __future__ import annotations

import os

import pytest


def on_ci() -> bool:
    """Whether the run is CI's (the CI variable set to true, 1 or yes)."""
    return os.environ.get("CI", "").strip().lower() in ("true", "1", "yes")


def _reason(report) -> str:
    longrepr = report.longrepr
    if isinstance(longrepr, tuple) and len(longrepr) == 3:
        return str(longrepr[2])
    return str(longrepr)


def _fail_skip(report, what: str) -> None:
    report.outcome = "failed"
    report.longrepr = (f"{what} skipped on CI, where every test must run "
                       f"(CI=true): {_reason(report)}")


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item, call):
    """On CI, a skipped test fails (an expected failure, xfail, stays as it is)."""
    outcome = yield
    report = outcome.get_result()
    if report.skipped and on_ci() and not hasattr(report, "wasxfail"):
        _fail_skip(report, item.nodeid)


@pytest.hookimpl(hookwrapper=True)
def pytest_make_collect_report(collector):
    """On CI, a module that skips as it is collected (importorskip) fails too."""
    outcome = yield
    report = outcome.get_result()
    if report.skipped and on_ci():
        _fail_skip(report, collector.nodeid or "a module")
