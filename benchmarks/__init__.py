"""Speed measurements, run from a checkout (``make bench``): ``python -m benchmarks.library``,
``python -m benchmarks.service``, ``python -m benchmarks.rerun_overhead``. Figures are
reported, never asserted: they are not tests."""
