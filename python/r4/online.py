"""Teachers for the online loop: who rates the windows an RL job asks about.

A teacher takes windows with :meth:`ask` and hands back ratings with
:meth:`answers`, never blocking the job:

* :class:`ThresholdTeacher` rates at once by thresholding each window's true
  return (a simulated rater, as in the R4 paper's online experiment);
* :class:`StudioTeacher` sends the windows to a live rating studio
  (``r4 studio --live``) and hands back each rating as people give it.

    teacher = r4.online.StudioTeacher(r4.studio.StudioClient.from_project("ratings/"), run="sac-seed0")
    ids = teacher.ask(windows)                # [(obs [T, D], act [T, A], true_return, frames or None)]
    ...                                       # keep training on the current reward
    for query, rating in teacher.answers():   # whatever arrived since the last call
        learner.add(*window_of[query][:2], rating)

``examples/policy/online.py --teacher studio`` runs SAC this way; see
``docs/live.md``.
"""

from __future__ import annotations

import collections
import threading
import time
from typing import Any, Optional, Sequence

import numpy as np

from .rollouts import Rollouts
from .studio import StudioClient, StudioError

__all__ = ["Teacher", "ThresholdTeacher", "StudioTeacher"]


class Teacher:
    """What the online loop asks: :meth:`ask` windows, :meth:`answers` ratings.

    Query ids count from 0 in the order windows were asked. An answer for an
    id already answered is a correction (a rater changed their rating)."""

    def ask(self, windows: Sequence, priority: Optional[Sequence[float]] = None) -> list:
        """Queues ``windows`` (``(obs, act, true_return, frames or None)``
        each) for rating; returns their query ids."""
        raise NotImplementedError

    def answers(self) -> list:
        """``(query id, class)`` pairs that arrived since the last call."""
        raise NotImplementedError

    @property
    def pending(self) -> int:
        """Queries asked and not yet answered."""
        raise NotImplementedError

    def stats(self) -> dict:
        """Counts and timings for the job's log."""
        return {"asked": 0, "answered": 0, "pending": self.pending}

    def close(self) -> None:
        """Stops any background work."""


class ThresholdTeacher(Teacher):
    """Rates each window at once: the number of ``bins`` (ascending return
    thresholds) at or below its true return, so ``len(bins) + 1`` classes."""

    def __init__(self, bins: Sequence[float]):
        self.bins = list(bins)
        self.returns: list = []
        self._out: list = []

    def rate(self, g: float) -> int:
        """The class of a true return ``g``."""
        return int(np.searchsorted(self.bins, g, side="right"))

    def ask(self, windows: Any, priority: Any = None) -> list:
        ids = []
        for w in windows:
            q = len(self.returns)
            self.returns.append(float(w[2]))
            self._out.append((q, self.rate(float(w[2]))))
            ids.append(q)
        return ids

    def rebin(self, bins: Sequence[float]) -> list:
        """Switches to ``bins`` and returns every rating so far under them (the
        R4 authors' ``redistribute_preferences``)."""
        self.bins = list(bins)
        return [self.rate(g) for g in self.returns]

    def answers(self) -> list:
        out, self._out = self._out, []
        return out

    @property
    def pending(self) -> int:
        return 0

    def stats(self) -> dict:
        return {"asked": len(self.returns), "answered": len(self.returns), "pending": 0}


class StudioTeacher(Teacher):
    """Sends windows to a live studio and hands back people's ratings.

    A background thread submits each :meth:`ask` as the batch
    ``"{run}/{first query id}"`` and long-polls ``/api/live/ratings``; the job
    only reads what has arrived. When the studio cannot be reached (restarted,
    say) it retries every ``retry`` seconds: a batch is acknowledged only once
    it is on disk, and sending a batch name again adds nothing, so nothing is
    lost or asked twice. A job started again with the same ``run`` and
    ``start_cursor=0`` gets every rating its batches already have.

    ``stats()`` gives ``asked``, ``answered``, ``pending``, the median and
    latest seconds from a batch's acknowledgement to a window's first rating
    (``latency_median``, ``latency_last``) and ``errors`` (refusals, e.g. a
    batch the studio would not take)."""

    def __init__(self, client: StudioClient, run: str = "job", wait: float = 5.0,
                 retry: float = 1.0, start_cursor: int = 0):
        self.client, self.run, self.wait, self.retry = client, run, wait, retry
        self._lock = threading.Lock()
        self._todo: collections.deque = collections.deque()  # (name, rollouts, priority, first id)
        self._asked = 0
        self._by_traj: dict = {}      # studio trajectory -> query id
        self._by_batch: dict = {}     # batch name -> first query id
        self._acked: dict = {}        # query id -> acknowledgement time
        self._answered: dict = {}     # query id -> class
        self._out: list = []
        self._early: list = []        # ratings of batches not yet mapped
        self._latency: list = []
        self.errors: list = []
        self.cursor = start_cursor
        self._stop = threading.Event()
        self._kick = threading.Event()
        self._thread = threading.Thread(target=self._work, name="r4-studio-teacher", daemon=True)
        self._thread.start()

    def ask(self, windows: Any, priority: Any = None) -> list:
        windows = list(windows)
        if not windows:
            return []
        with self._lock:
            first = self._asked
            self._asked += len(windows)
            name = f"{self.run}/{first}"
            self._todo.append((name, Rollouts.from_windows(windows),
                               None if priority is None else list(priority), first))
        self._kick.set()
        return list(range(first, first + len(windows)))

    def answers(self) -> list:
        with self._lock:
            out, self._out = self._out, []
        return out

    @property
    def pending(self) -> int:
        with self._lock:
            return self._asked - len(self._answered)

    def stats(self) -> dict:
        with self._lock:
            lat = sorted(self._latency)
            return {"asked": self._asked, "answered": len(self._answered),
                    "pending": self._asked - len(self._answered),
                    "latency_median": lat[len(lat) // 2] if lat else None,
                    "latency_last": self._latency[-1] if self._latency else None,
                    "errors": len(self.errors)}

    def close(self) -> None:
        self._stop.set()
        self._kick.set()
        self._thread.join(timeout=self.wait + 10)

    # ---- the background thread ----
    def _work(self) -> None:
        while not self._stop.is_set():
            try:
                self._submit_all()
                # Short waits while batches wait to go out, long ones otherwise.
                wait = 0.5 if self._todo else self.wait
                got = self.client.ratings(self.cursor, wait=wait)
                self._take(got)
            except StudioError as e:
                if "cannot reach" not in str(e):
                    self.errors.append(str(e))
                self._kick.wait(self.retry)
                self._kick.clear()

    def _submit_all(self) -> None:
        while self._todo and not self._stop.is_set():
            name, rollouts, priority, first = self._todo[0]
            try:
                landed = self.client.submit(name, rollouts, priority)
            except StudioError as e:
                if "cannot reach" in str(e):
                    raise
                # Refused: it will not be taken on a retry either.
                self.errors.append(str(e))
                self._todo.popleft()
                with self._lock:
                    for q in range(first, first + len(rollouts)):
                        self._answered.setdefault(q, None)
                continue
            now = time.time()
            with self._lock:
                self._by_batch[name] = first
                for row in range(landed["count"]):
                    self._by_traj[landed["first"] + row] = first + row
                    self._acked.setdefault(first + row, now)
                early, self._early = self._early, []
            self._todo.popleft()
            if early:
                self._take({"cursor": self.cursor, "ratings": early})

    def _take(self, got: dict) -> None:
        now = time.time()
        with self._lock:
            for r in got.get("ratings", []):
                batch = r.get("batch")
                if batch is None or not batch.startswith(self.run + "/"):
                    continue
                q = self._by_traj.get(r["traj"])
                if q is None:
                    # Rated before this job's submit answer was read: keep it.
                    self._early.append(r)
                    continue
                if r.get("rating") is None:
                    continue
                if self._answered.get(q) is None and q in self._acked:
                    self._latency.append(now - self._acked[q])
                if self._answered.get(q) != r["rating"]:
                    self._answered[q] = r["rating"]
                    self._out.append((q, int(r["rating"])))
            self.cursor = max(self.cursor, int(got.get("cursor", self.cursor)))
