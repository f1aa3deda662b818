"""The benchmark's arithmetic (its timings are not tested: benchmarks print, tests assert)."""

from experiments import bench


def test_paired_ratio_compares_simulated_seconds(monkeypatch):
    """1000 agent steps/s of 0.1 s against 200k physics steps/s of 1 ms: 100 / 200 sim s/s."""
    rates = iter([1000.0, 200_000.0] * 3)
    monkeypatch.setattr(bench, "_rate", lambda fn: next(rates))
    env_rate, raw_rate, ratio = bench.paired(lambda: 0, 0.1, lambda: 0, 0.001, repeats=3)
    assert (env_rate, raw_rate) == (1000.0, 200_000.0)
    assert ratio == 0.5
