"""Fixtures of the console tests: runs with the console attached, and Debian's chromium to look at them."""

from __future__ import annotations

import os

import pytest

from console_kit import CHROMIUM, CHROMIUM_ARGS, ConsoleRun, start_console_run

@pytest.fixture
def console_runs():
    """Start console runs; each is stopped (operator Stop) and joined at the end of the test."""
    runs: list[ConsoleRun] = []

    def start(*args, **kwargs) -> ConsoleRun:
        handle = start_console_run(*args, **kwargs)
        runs.append(handle)
        return handle

    yield start
    for handle in runs:
        handle.release()
        handle.run.operator.stop("test over")
        handle.thread.join(30.0)


@pytest.fixture(scope="session")
def browser():
    sync_api = pytest.importorskip("playwright.sync_api", reason="Playwright is in the test extra")
    if not os.access(CHROMIUM, os.X_OK):
        pytest.skip(f"Debian's chromium is not installed at {CHROMIUM} (run-tests installs it)")
    with sync_api.sync_playwright() as pw:
        b = pw.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
        yield b
        b.close()


@pytest.fixture
def page(browser):
    context = browser.new_context(viewport={"width": 1280, "height": 900})
    p = context.new_page()
    yield p
    context.close()
