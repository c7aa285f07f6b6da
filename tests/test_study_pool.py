"""The study's job driver (``companion.study._pool.ordered_results``): results in job order, and a slow job at
the head of the queue does not starve the other workers (a study's rare plan of tens of seconds held the whole
pool idle behind it once the jobs that finished after it filled the window). Driven by events, not timing."""

from __future__ import annotations

import threading
from concurrent.futures import ThreadPoolExecutor

from companion.study._pool import ordered_results

N_JOBS = 12


def test_a_slow_first_job_does_not_hold_up_the_others() -> None:
    release = threading.Event()
    finished: list[int] = []
    lock = threading.Lock()

    def job(i: int) -> int:
        if i == 0:  # the slow one: finishes only once every other job has (or after 30 s: the test then fails)
            release.wait(30.0)
        with lock:
            finished.append(i)
            if len(finished) == N_JOBS - 1:
                release.set()
        return i

    with ThreadPoolExecutor(max_workers=2) as ex:
        out = list(ordered_results(ex, job, ((i,) for i in range(N_JOBS)), window=2))
    assert out == list(range(N_JOBS))  # in job order, whatever order they finished in
    assert finished[-1] == 0, finished  # the other worker ran all eleven jobs while the first was slow
    assert release.is_set()


def test_the_buffer_of_results_ahead_is_bounded() -> None:
    release = threading.Event()
    started: list[int] = []
    seen_by_slow_job: list[int] = []
    done = [0]

    def job(i: int) -> int:
        started.append(i)
        if i == 0:
            release.wait(30.0)
            seen_by_slow_job.extend(started)
        return i

    def on_done() -> None:
        done[0] += 1
        if done[0] == 4:  # jobs 1-4 fill the buffer (ahead=4): no job may start now until job 0 is done
            release.set()

    with ThreadPoolExecutor(max_workers=2) as ex:
        out = list(ordered_results(ex, job, ((i,) for i in range(N_JOBS)), window=2, ahead=4, on_done=on_done))
    assert out == list(range(N_JOBS))
    assert sorted(seen_by_slow_job) == [0, 1, 2, 3, 4]
