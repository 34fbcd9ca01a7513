"""Progress bars of the commands: on stderr, only on a terminal, never with ``--quiet``.

The library reports progress through small hooks and never draws anything:
the replication driver's ``Progress`` protocol (``update(n)``,
``set_total(n)``, passed to :func:`aoi_des.simulate`) and the planner's
:func:`~aoi_des.planning.cycle.observe_brute_force` callback. This module
turns them into tqdm bars.

A bar appears only when stderr is a terminal and ``--quiet`` is not given
(none when stderr is piped or redirected), and only once its work has taken
:data:`DELAY_S` seconds, so that a short run prints nothing but its result.
The environment variable ``AOI_DES_PROGRESS_DELAY`` (seconds, e.g. ``0``)
overrides the delay.
"""

from __future__ import annotations

import contextlib
import os
import sys
from collections.abc import Iterator
from typing import Any

from tqdm import tqdm

from aoi_des.planning.cycle import observe_brute_force

__all__ = ["DELAY_S", "ReplicationBar", "brute_force_bar", "delay_s", "replication_bar", "wanted"]

#: Seconds of work before a bar is drawn (``AOI_DES_PROGRESS_DELAY`` overrides it).
DELAY_S = 2.0
DELAY_VARIABLE = "AOI_DES_PROGRESS_DELAY"


def wanted(quiet: bool = False) -> bool:
    """Whether to draw bars: stderr is a terminal and ``--quiet`` was not given."""
    if quiet:
        return False
    try:
        return sys.stderr.isatty()
    except (AttributeError, ValueError):  # replaced or closed stderr
        return False


def delay_s() -> float:
    """The delay [s] before a bar is drawn: ``AOI_DES_PROGRESS_DELAY``, else :data:`DELAY_S`."""
    text = os.environ.get(DELAY_VARIABLE, "").strip()
    try:
        value = float(text) if text else DELAY_S
    except ValueError:
        return DELAY_S
    return value if value >= 0 else DELAY_S


def _bar(desc: str, unit: str, bar_format: str | None = None) -> Any:
    return tqdm(desc=desc, unit=unit, file=sys.stderr, delay=delay_s(), dynamic_ncols=True,
                leave=True, bar_format=bar_format)


class ReplicationBar:
    """The replication driver's ``Progress``: a bar of replications done of the total.

    The total grows with a sequential run (the driver sets it at every
    checkpoint). The bar, and with it its delay, starts when the driver
    first reports (the replications' total), not while the plans are made.
    """

    def __init__(self, desc: str = "simulating") -> None:
        self.desc = desc
        self.bar: Any = None

    def _started(self) -> Any:
        if self.bar is None:
            self.bar = _bar(self.desc, "rep")
        return self.bar

    def update(self, n: int) -> None:
        self._started().update(n)

    def set_total(self, total: int) -> None:
        # No refresh: it would draw the bar before its delay; the next update does.
        self._started().total = total

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


@contextlib.contextmanager
def replication_bar(enabled: bool, desc: str = "simulating") -> Iterator[ReplicationBar | None]:
    """A :class:`ReplicationBar` closed on exit, or None when ``enabled`` is False."""
    if not enabled:
        yield None
        return
    bar = ReplicationBar(desc)
    try:
        yield bar
    finally:
        bar.close()


@contextlib.contextmanager
def brute_force_bar(enabled: bool) -> Iterator[None]:
    """Count the brute-force cycle searches of the block on a bar (when ``enabled``).

    A search takes seconds on the paper scenario and a plan makes tens of
    them; the number a plan needs is known only as it goes (it depends on
    the cycles chosen), so the bar counts searches and their rate.
    """
    if not enabled:
        yield
        return
    bar = _bar("planning, brute-force cycle searches", "search",
               "{desc}: {n_fmt} [{elapsed}, {rate_inv_fmt}]")
    try:
        with observe_brute_force(lambda: bar.update(1)):
            yield
    finally:
        bar.close()
