"""The benchmark scripts run (tiny sizes) and report positive throughputs; no timing is asserted."""
import importlib.util
import os

ROOT = os.path.join(os.path.dirname(__file__), "..")


def _load(name):
    spec = importlib.util.spec_from_file_location(name, os.path.join(ROOT, "benchmarks", f"{name}.py"))
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_sim_throughput_runs():
    rows = _load("sim_throughput").main(["--sizes", "4", "--seconds", "0.01"])
    assert len(rows) == 2 and all(min(r[2:]) > 0 for r in rows)
