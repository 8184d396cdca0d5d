import numpy as np
import pytest

from hsmc.sim.wall import DEG, WallWorld, laser_range, preset


def test_chunking_does_not_change_the_stream():
    a = WallWorld(preset("translate5"), seed=3)
    b = WallWorld(preset("translate5"), seed=3)
    one = a.step(1000)
    parts = [b.step(n) for n in (1, 99, 400, 500)]
    for field in ("motor", "sensor", "config", "d"):
        joined = np.concatenate([getattr(p, field) for p in parts])
        np.testing.assert_allclose(getattr(one, field), joined, rtol=1e-12, atol=1e-12)
    np.testing.assert_array_equal(one.seq, np.arange(1000))


def test_motor_reflects_inside_range_and_sensor_follows_wall():
    w = WallWorld(preset("translate-rotate-3x2", sigma_s=0.0), seed=1)
    c = w.step(20000)
    assert c.motor.min() >= -60 * DEG - 1e-12 and c.motor.max() <= 60 * DEG + 1e-12
    rho = laser_range(c.motor[:, 0], c.d, c.phi, 6.0)
    np.testing.assert_allclose(c.sensor[:, 0], rho)
    assert c.sensor.max() <= 6.0
    # reflecting walk explores the whole range roughly uniformly
    hist, _ = np.histogram(c.motor, bins=4, range=(-60 * DEG, 60 * DEG))
    assert hist.min() > 0.15 * len(c)


def test_switch_rate_and_configurations():
    c = WallWorld(preset("translate5"), seed=0).step(50000)
    changed = np.mean(c.config[1:] != c.config[:-1])
    assert changed == pytest.approx(0.1 * 4 / 5, abs=0.01)  # a uniform draw may repeat
    assert set(np.unique(c.d)) == {1.0, 1.5, 2.0, 2.5, 3.0}


def test_continuous_world_stays_in_interval():
    c = WallWorld(preset("translate-continuous"), seed=0).step(20000)
    assert c.d.min() >= 1.0 and c.d.max() <= 3.0
    assert len(np.unique(c.d)) > 1000
    assert np.all(c.config == -1)


def test_bad_parameters_are_rejected():
    with pytest.raises(ValueError, match="unknown scenario"):
        preset("nope")
    with pytest.raises(ValueError):
        preset("translate5", p_change=2.0)
