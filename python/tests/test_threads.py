"""Threads give the answers one thread gives, and run while a fit runs
(the GIL is released)."""

from __future__ import annotations

import threading
import time
from concurrent.futures import ThreadPoolExecutor

import spacetime


def jobs(clip):
    return [
        lambda: spacetime.terrain(clip, seed=1)[0].to_bvh(),
        lambda: spacetime.terrain(clip, seed=2, amplitude=0.1)[0].to_bvh(),
        lambda: spacetime.retarget(clip, scale={"legs": 1.2})[0].to_bvh(),
        lambda: spacetime.morph(clip, {"legs": [(0, 1.0), (200, 1.3)]})[0].to_bvh(),
        lambda: clip.positions().tobytes(),
        lambda: spacetime.read_bvh(clip.to_bvh()).to_bvh(),
    ]


def test_threads_give_the_answers_of_one_thread():
    clip = spacetime.example_walk()
    one = [job() for job in jobs(clip)]
    with ThreadPoolExecutor(max_workers=4) as pool:
        for _ in range(2):
            futures = [pool.submit(job) for job in jobs(clip) * 2]
            many = [f.result() for f in futures]
            assert many == one * 2


def test_the_gil_is_released_during_a_fit():
    clip = spacetime.example_walk(steps=30)
    inside = {}

    def fit():
        inside["start"] = time.perf_counter()
        spacetime.terrain(clip, seed=5)
        inside["end"] = time.perf_counter()

    ticks = []
    t = threading.Thread(target=fit)
    t.start()
    while t.is_alive():
        ticks.append(time.perf_counter())
        time.sleep(0.001)
    t.join()
    start, end = inside["start"], inside["end"]
    middle = [x for x in ticks if start + 0.2 * (end - start) < x < end - 0.2 * (end - start)]
    # Were the GIL held for the whole call, this thread could not have run
    # in its middle.
    assert len(middle) > 5, (len(middle), end - start)
