"""A ROS_DOMAIN_ID no other run on this host is using (plain Python, no rclpy).

Tests, benchmarks and soaks each bring up whole stacks whose topic names are identical
(``/robot_0/scan`` ...). Two of them on one DDS domain hear each other: a second simulator's
scans, odometry and maps reach the first run's nodes, robots stop and results are wrong.
Picking the domain from the process id (``1 + pid % 100``) collides whenever two runs
overlap with pids 100 apart, which on a busy host is a matter of minutes. So every run
*claims* its domain: an exclusive, non-blocking ``flock`` on one file per domain, held for
the life of the claiming process. The kernel drops the lock when the process dies, however
it dies, so a crash never leaks a domain.
"""

from __future__ import annotations

import fcntl
import os
import tempfile
from pathlib import Path
from typing import IO

# Fast DDS maps domain d to UDP ports 7400 + 250 d + ...; 232 is the largest that fits in
# 16 bits. Domain 0 (ROS's default) is left to a user's own, unclaimed runs.
LOWEST, HIGHEST = 1, 232

_held: dict[int, IO] = {}   # domain -> its open, locked file (kept for the process's life)


def lock_dir() -> Path:
    """Where the per-domain lock files live (shared by every user of this host's /tmp)."""
    return Path(tempfile.gettempdir()) / "giant_ros_domains"


def claim_domain(exclude: set[int] | None = None) -> int:
    """Lock and return a free domain in [LOWEST, HIGHEST], starting the search at a point
    given by the pid so that concurrent claimers rarely contend for the same file.

    Domains this process already holds are skipped (a process may need several, e.g. the
    soak's probe and a benchmark's stack). Raises RuntimeError when all are taken.
    """
    d = lock_dir()
    d.mkdir(parents=True, exist_ok=True)
    span = HIGHEST - LOWEST + 1
    start = os.getpid() % span
    for i in range(span):
        domain = LOWEST + (start + i) % span
        if domain in _held or (exclude and domain in exclude):
            continue
        f = open(d / f"{domain}.lock", "a")  # noqa: SIM115 - kept open: the lock is the file
        try:
            fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            f.close()
            continue
        _held[domain] = f
        return domain
    raise RuntimeError(f"no free ROS_DOMAIN_ID in {LOWEST}..{HIGHEST}: every one is locked "
                       f"by another run (lock files in {d})")


def held_domains() -> set[int]:
    """The domains this process has claimed and not released."""
    return set(_held)


def release_domain(domain: int) -> None:
    """Give a claimed domain back before the process ends (no-op if not held)."""
    f = _held.pop(domain, None)
    if f is not None:
        f.close()


def ensure_domain_env(env: dict[str, str] | None = None) -> int:
    """``ROS_DOMAIN_ID`` of ``env`` (default ``os.environ``): kept when the user set it,
    otherwise a claimed one is written there. Returns the domain."""
    env = os.environ if env is None else env
    value = env.get("ROS_DOMAIN_ID", "").strip()
    if value:
        return int(value)
    domain = claim_domain()
    env["ROS_DOMAIN_ID"] = str(domain)
    return domain
