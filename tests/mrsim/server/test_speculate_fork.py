"""The verification pool survives a fork: a forked child (a sweep worker) gets a pool of its own."""

import multiprocessing as mp

import pytest

from mrsim.server import speculate


def _submit_in_child(queue) -> None:
    pool = speculate.shared_pool(2)
    queue.put(pool.submit(lambda: 41 + 1).result(timeout=20))


@pytest.mark.skipif("fork" not in mp.get_all_start_methods(), reason="no fork start method here")
def test_a_forked_child_gets_a_working_pool():
    pool = speculate.shared_pool(2)
    assert pool.submit(lambda: 1).result(timeout=20) == 1  # the parent's pool has live threads
    ctx = mp.get_context("fork")
    queue = ctx.Queue()
    child = ctx.Process(target=_submit_in_child, args=(queue,))
    child.start()
    child.join(timeout=60)
    alive = child.is_alive()
    if alive:
        child.kill()
    assert not alive, "the forked child's verification work never ran (inherited a dead pool)"
    assert child.exitcode == 0 and queue.get(timeout=5) == 42
