"""Under pytest-xdist (`-n N`), each worker takes its share of the cores for torch's and numba's thread
pools, so N workers do not run N times the cores' threads (spinning OpenMP workers slow every test)."""
import os


def pytest_configure(config):
    workers = int(os.environ.get("PYTEST_XDIST_WORKER_COUNT", "0"))
    if workers > 1:
        from mmtorchrl.physics.obstacles import set_num_threads

        set_num_threads(max(1, (os.cpu_count() or 1) // workers))
