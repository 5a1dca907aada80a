"""giant_common.executor: which executor the nodes spin, chosen by GIANT_EXECUTOR."""

from __future__ import annotations

import pytest

rclpy = pytest.importorskip("rclpy")
from giant_common.executor import ENV, make_executor  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402


@pytest.fixture
def context():
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    yield ctx
    rclpy.shutdown(context=ctx)


def test_default_is_the_events_executor(context, monkeypatch):
    monkeypatch.delenv(ENV, raising=False)
    ex = make_executor(context)
    assert type(ex).__name__ == "EventsExecutor"
    ex.shutdown()


def test_single_threaded_on_request(context, monkeypatch):
    monkeypatch.setenv(ENV, "single_threaded")
    assert isinstance(make_executor(context), SingleThreadedExecutor)


def test_unknown_kind_names_the_choices(context, monkeypatch):
    monkeypatch.setenv(ENV, "multi")
    choices = r"\['events', 'single_threaded'\]"
    with pytest.raises(ValueError, match=rf"GIANT_EXECUTOR='multi'.*{choices}"):
        make_executor(context)
