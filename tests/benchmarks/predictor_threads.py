"""Torch threads for the trajectory predictor when two tune jobs run side by side.

    .venv/bin/python tests/benchmarks/predictor_threads.py [rounds]

The tuning stage runs two jobs at once on 2 cores (hydra/launcher=local, batch 2). This
starts two processes together, each evaluating BEVFusion-e skipping 4 frames with
'prediction' filling on level 1's training scenarios (4 emulator draws, cached detections),
with torch limited to 1 or to 2 threads, and prints each round's slower process's
evaluation time; rounds alternate the two settings (default 2 rounds each), so the
machine's drift reaches both (docs/performance.md; the reason for tune.threads = 1).
"""

from __future__ import annotations

import multiprocessing
import sys
import time


def _evaluate(threads: int, barrier, queue) -> None:
    import torch

    from enead.perception.configuration import Configuration
    from enead.tuning.experiment import TuningInputs

    torch.set_num_threads(threads)
    inputs = TuningInputs.compose(["tune.draws=4"], workers=0, purpose="the threads script")
    evaluator = inputs.evaluator(1)
    configuration = Configuration("bevfusion_e", 4, "prediction")
    evaluator.evaluate(configuration)  # the draws emulated and cached, the imports warm
    barrier.wait()  # both processes time the same seconds
    start = time.perf_counter()
    evaluator.evaluate(configuration)
    queue.put(time.perf_counter() - start)


def side_by_side(threads: int) -> float:
    """The slower of two simultaneous evaluations, each under ``threads`` torch threads."""
    context = multiprocessing.get_context("spawn")
    queue, barrier = context.Queue(), context.Barrier(2)
    workers = [context.Process(target=_evaluate, args=(threads, barrier, queue)) for _ in range(2)]
    for worker in workers:
        worker.start()
    results = [queue.get() for _ in workers]
    for worker in workers:
        worker.join()
    return max(results)


def main(rounds: int) -> None:
    for round_number in range(rounds):
        for threads in (1, 2):
            seconds = side_by_side(threads)
            print(f"round {round_number + 1}, {threads} thread(s) per job: {seconds:.2f} s")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 2)
