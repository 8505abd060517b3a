"""Under pytest-xdist (`-n N`), each worker takes its share of the cores for torch's and numba's thread
pools, so N workers do not run N times the cores' threads (spinning OpenMP workers slow every test).
The share is also put in OMP_NUM_THREADS before torch loads, so the OpenMP runtime starts with it and
the train.py / evaluate.py subprocesses that tests launch inherit it."""
import os

_WORKERS = int(os.environ.get("PYTEST_XDIST_WORKER_COUNT", "0"))
_SHARE = max(1, (os.cpu_count() or 1) // max(_WORKERS, 1))
if _WORKERS > 1:
    os.environ.setdefault("OMP_NUM_THREADS", str(_SHARE))


def pytest_configure(config):
    if _WORKERS > 1:
        from mmtorchrl.physics.obstacles import set_num_threads

        set_num_threads(_SHARE)
