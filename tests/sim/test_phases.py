"""Schedules of configurations (phases) in the wall world."""

import numpy as np
import pytest

from hsmc.sim.wall import WallWorld, WorldConfig, parse_phases, preset


def test_phases_parse_and_schedule_the_active_sets():
    assert parse_phases("40000:0,1,2;40000:0-4") == ((40000, (0, 1, 2)), (40000, (0, 1, 2, 3, 4)))
    for bad in ("", "40000", "x:0", "10:a"):
        with pytest.raises(ValueError):
            parse_phases(bad)
    with pytest.raises(ValueError, match="not in 0..4"):
        WorldConfig(phases=((100, (7,)),))
    cfg = preset("translate5-return")
    c = WallWorld(cfg, seed=3).step(120000)
    assert set(np.unique(c.config[:30000])) == {0, 1}
    assert set(np.unique(c.config[30000:90000])) == {2, 3}
    assert set(np.unique(c.config[90000:])) == {0, 1}
    parts = [WallWorld(cfg, seed=3).step(0)]  # chunking does not change the stream
    w = WallWorld(cfg, seed=3)
    parts = [w.step(n) for n in (1, 29999, 7, 60000, 29993)]
    np.testing.assert_array_equal(np.concatenate([p.config for p in parts]), c.config)
    np.testing.assert_allclose(np.vstack([p.sensor for p in parts]), c.sensor, atol=1e-9)


def test_sim_rejects_a_bad_schedule_in_one_line():
    import subprocess
    import sys

    for bad, msg in (("10:0,9", "not in 0..4"), ("abc", "bad phase")):
        out = subprocess.run([sys.executable, "-m", "hsmc", "sim", "--phases", bad],
                             capture_output=True, text=True, timeout=60)
        assert out.returncode == 2 and msg in out.stderr
        assert "Traceback" not in out.stderr and len(out.stderr.strip().splitlines()) == 1
