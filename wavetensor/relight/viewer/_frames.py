"""Frames computed in the background: one worker thread, the newest request wins.

The page's event loop only files requests (:meth:`LatestWorker.submit`); the worker computes
them one at a time and hands each result to ``deliver``.  A request filed while another is
waiting replaces it (counted in :attr:`LatestWorker.superseded`): a burst of slider moves costs
at most the frame being computed plus one, never a queue.
"""
from __future__ import annotations

import threading
import time

__all__ = ["LatestWorker"]


class LatestWorker:
    """Run ``compute(request)`` in a daemon thread for the newest request only.

    Parameters
    ----------
    compute : callable
        ``compute(request) -> result``; an exception is passed to ``fail``.
    deliver : callable
        ``deliver(request, result, seconds)``, called from the worker thread.
    fail : callable
        ``fail(request, exception)``, called from the worker thread.
    name : str
        The thread's name.

    Examples
    --------
    >>> got = []
    >>> w = LatestWorker(lambda r: r * 2, lambda r, res, s: got.append(res),
    ...                  lambda r, e: None)
    >>> w.submit(21); w.wait_idle(5.0)
    True
    >>> w.stop(); got
    [42]
    """

    def __init__(self, compute, deliver, fail, name="wavetensor-view-frames"):
        self._compute, self._deliver, self._fail = compute, deliver, fail
        self._cv = threading.Condition()
        self._pending = None
        self._has_pending = False
        self._busy = False
        self._stopped = False
        self.submitted = 0
        self.computed = 0
        self.superseded = 0
        self.failed = 0
        self._thread = threading.Thread(target=self._run, name=name, daemon=True)
        self._thread.start()

    def submit(self, request):
        """File ``request``, replacing one still waiting (never blocks)."""
        with self._cv:
            if self._stopped:
                return
            if self._has_pending:
                self.superseded += 1
            self._pending, self._has_pending = request, True
            self.submitted += 1
            self._cv.notify_all()

    @property
    def has_pending(self):
        """Whether a request is waiting (a newer frame will follow the current one)."""
        with self._cv:
            return self._has_pending

    def _run(self):
        while True:
            with self._cv:
                while not self._has_pending and not self._stopped:
                    self._cv.wait()
                if self._stopped:
                    return
                req, self._pending, self._has_pending = self._pending, None, False
                self._busy = True
            t0 = time.perf_counter()
            try:
                res = self._compute(req)
            except Exception as exc:            # noqa: BLE001 - shown on the page
                self.failed += 1
                self._call(self._fail, req, exc)
            else:
                self.computed += 1
                self._call(self._deliver, req, res, time.perf_counter() - t0)
            with self._cv:
                self._busy = False
                self._cv.notify_all()

    @staticmethod
    def _call(fn, *args):
        try:
            fn(*args)
        except Exception:                       # noqa: BLE001 - a closed page, a dead loop
            pass

    def wait_idle(self, timeout=None):
        """Block until nothing is waiting or computing; False on timeout."""
        end = None if timeout is None else time.monotonic() + timeout
        with self._cv:
            while self._has_pending or self._busy:
                left = None if end is None else end - time.monotonic()
                if left is not None and left <= 0:
                    return False
                self._cv.wait(left)
            return True

    def stop(self, timeout=10.0):
        """Drop a waiting request, let the current frame finish and end the thread."""
        with self._cv:
            self._stopped = True
            self._pending, self._has_pending = None, False
            self._cv.notify_all()
        self._thread.join(timeout)
