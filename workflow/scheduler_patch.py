"""Keep Snakemake's scheduler from spinning while long jobs run (a workaround for Snakemake 9).

Snakemake 9's job scheduler (``snakemake.scheduling.job_scheduler.JobScheduler``, checked on
9.27.1) ends every scheduling pass by arming a ``threading.Timer`` of ``--max-jobs-per-timespan``'s
timespan (1 s by default) that releases the scheduler semaphore, i.e. starts another pass. Every
job completion also starts a pass, and that pass arms one more timer, so the number of perpetual
timer chains grows by one per finished job. After the ~350 SysAdmin jobs that precede the N = 8
metric, the scheduler made ~350 passes a second, each starting a thread, and used a third of a core
(measured with py-spy: nearly all of it in ``Thread.start`` inside ``_schedule_reevalutation``) that
the running jobs on a 2-core machine could not have.

The re-evaluation exists only so that jobs held back by the rate limit get scheduled once the
timespan has passed; one pending timer does that as well as any number. ``apply()`` therefore makes
``_schedule_reevalutation`` arm a timer only when none is due as soon or sooner, and makes the timer
a daemon thread so that Snakemake's exit does not wait for it. Scheduling decisions are unchanged.
"""

from __future__ import annotations

import os
import threading
import time


def _schedule_reevaluation_once(self, delay) -> None:
    """Arm a re-evaluation in ``delay`` s unless one is already due no later.

    Replaces ``JobScheduler._schedule_reevalutation``; pending timers never outnumber the distinct
    delays in use (one: the rate limiter's timespan).
    """
    lock = self.__dict__.setdefault("_rdabs_reeval_lock", threading.Lock())
    due = time.monotonic() + float(delay)
    with lock:
        pending = self.__dict__.setdefault("_rdabs_reeval_due", set())
        if any(t <= due for t in pending):
            return
        pending.add(due)

    def fire():
        with lock:
            pending.discard(due)
        self._open_jobs.release()

    timer = threading.Timer(delay, fire)
    timer.daemon = True
    timer.start()


def apply() -> bool:
    """Install the workaround; ``True`` if installed (``RDABS_SCHEDULER_PATCH=0`` turns it off)."""
    if os.environ.get("RDABS_SCHEDULER_PATCH", "1") == "0":
        return False
    try:
        from snakemake.scheduling.job_scheduler import JobScheduler
    except ImportError:  # a Snakemake without this module does not have the defect either
        return False
    if not hasattr(JobScheduler, "_schedule_reevalutation"):
        return False
    JobScheduler._schedule_reevalutation = _schedule_reevaluation_once
    return True
