"""ROS_DOMAIN_ID claiming: concurrent runs get distinct domains, a dead run frees its own."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap

import pytest

from giant_common import domain as dom

HOLDER = textwrap.dedent("""
    import sys, time
    from giant_common.domain import claim_domain
    print(claim_domain(), flush=True)
    time.sleep(float(sys.argv[1]))
""")


def _holder(seconds: float) -> tuple[subprocess.Popen, int]:
    p = subprocess.Popen([sys.executable, "-c", HOLDER, str(seconds)], stdout=subprocess.PIPE,
                         text=True)
    return p, int(p.stdout.readline())


def test_claims_in_one_process_are_distinct_and_in_range() -> None:
    got = [dom.claim_domain() for _ in range(5)]
    try:
        assert len(set(got)) == 5
        assert all(dom.LOWEST <= d <= dom.HIGHEST for d in got)
    finally:
        for d in got:
            dom.release_domain(d)


def _claim_all() -> list[int]:
    """Every domain still free (this process's and other runs' held ones excepted)."""
    got = []
    while True:
        try:
            got.append(dom.claim_domain())
        except RuntimeError:
            return got


def _release(domains: list[int]) -> None:
    for d in domains:
        dom.release_domain(d)


def test_a_domain_held_by_another_process_is_skipped_and_freed_when_it_dies() -> None:
    p, theirs = _holder(60.0)
    mine: list[int] = []
    try:
        mine = _claim_all()
        assert mine and theirs not in mine
        p.kill()                                  # SIGKILL: the kernel drops its lock
        p.wait()
        assert dom.claim_domain() == theirs       # the only free one left
        mine.append(theirs)
    finally:
        p.kill()
        p.wait()
        _release(mine)


def test_all_taken_is_a_clear_error() -> None:
    got = _claim_all()
    try:
        try:
            dom.claim_domain()
        except RuntimeError as e:
            assert "no free ROS_DOMAIN_ID" in str(e) and str(dom.lock_dir()) in str(e)
        else:
            raise AssertionError("claim_domain() succeeded with every domain taken")
    finally:
        _release(got)


def test_a_user_set_domain_is_kept() -> None:
    env = {"ROS_DOMAIN_ID": "42"}
    assert dom.ensure_domain_env(env) == 42 and env["ROS_DOMAIN_ID"] == "42"
    env = {}
    d = dom.ensure_domain_env(env)
    try:
        assert env["ROS_DOMAIN_ID"] == str(d)
    finally:
        dom.release_domain(d)


def test_the_test_session_itself_holds_its_domain() -> None:
    """conftest claimed this session's domain: another process cannot take it."""
    ours = int(os.environ["ROS_DOMAIN_ID"])
    if ours not in dom.held_domains():
        pytest.skip("ROS_DOMAIN_ID was set by the user, not claimed")
    out = subprocess.run([sys.executable, "-c", textwrap.dedent("""
        from giant_common import domain as d
        got = []
        while True:
            try:
                got.append(d.claim_domain())
            except RuntimeError:
                break
        print(" ".join(map(str, got)))
    """)], capture_output=True, text=True, check=True)
    theirs = {int(x) for x in out.stdout.split()}
    assert ours not in theirs and len(theirs) >= 1
