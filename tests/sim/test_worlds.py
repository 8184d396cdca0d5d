"""The command-driven worlds (arm, rooms, pendulum, car) and the registry that names every
world: determinism, chunk invariance, shapes, the documented dwell, and each world's
physics checked against its own definition."""

import sys

import numpy as np
import pytest

from hsmc.sim import make_world, world_names
from hsmc.sim.arm import hand_position
from hsmc.sim.rooms import RoomsConfig, RoomsWorld
from hsmc.sim.switching import SmoothPolicy, StickySwitch
from hsmc.sim.worlds import WORLDS

SHAPES = {"arm": (2, 3), "rooms": (2, 4), "pendulum": (1, 3), "car": (1, 2)}


def _world(name, seed=0, **over):
    if name in ("pendulum", "car"):
        pytest.importorskip("gymnasium")
    return make_world(name, seed, **over)


@pytest.mark.parametrize("name", sorted(WORLDS))
def test_seeded_chunk_invariant_and_shaped(name):
    one = _world(name, 3).step(3000)
    w = _world(name, 3)
    parts = [w.step(n) for n in (1, 99, 0, 900, 2000)]
    for f in ("motor", "sensor", "config", "d", "t"):
        joined = np.concatenate([getattr(p, f) for p in parts])
        np.testing.assert_allclose(getattr(one, f), joined, rtol=1e-12, atol=1e-12)
    np.testing.assert_array_equal(one.seq, np.arange(3000))
    dm, ds = SHAPES[name]
    assert one.motor.shape == (3000, dm) and one.sensor.shape == (3000, ds)
    assert one.config.dtype == np.int64 and set(np.unique(one.config)) <= {0, 1, 2}
    assert w.motor_kind == "command" and w.n_contexts == 3
    other = _world(name, 4).step(3000)
    assert not np.allclose(one.sensor, other.sensor)


@pytest.mark.parametrize("dwell", [300.0, 1000.0])
def test_sticky_switch_has_the_documented_dwell_and_always_changes(dwell):
    sw = StickySwitch(3, dwell, np.random.SeedSequence(0))
    labels, switched = sw.step(400_000)
    changes = np.flatnonzero(np.diff(labels)) + 1
    np.testing.assert_array_equal(changes, np.flatnonzero(switched[1:]) + 1)  # never a no-op
    mean_dwell = len(labels) / len(changes)
    assert 0.9 * dwell < mean_dwell < 1.1 * dwell
    assert np.bincount(labels).min() > 0.25 * len(labels)  # every context is visited


def test_smooth_policy_has_its_stationary_std_and_correlation():
    u = SmoothPolicy(2, 3.0, 0.8, np.random.SeedSequence(1)).step(100_000)
    assert np.allclose(u.std(0), 3.0, rtol=0.05)
    lag1 = np.corrcoef(u[1:, 0], u[:-1, 0])[0, 1]
    assert abs(lag1 - 0.8) < 0.02


def test_arm_contact_only_inside_the_active_placement():
    w = make_world("arm", 2, sensor_noise=0.0)
    c = w.step(40000)
    cfg = w.config
    hand = hand_position(c.sensor[:, :2], cfg.links)
    centres = np.asarray(cfg.placements)
    inside = np.linalg.norm(hand[:, None, :] - centres[None], axis=2) < cfg.radius  # (n, 3)
    active = inside[np.arange(len(c)), c.config]
    np.testing.assert_array_equal(c.sensor[:, 2] == 1.0, active)
    # aliased: the hand is often inside a placement that is not active, and feels nothing
    idle = inside.any(1) & ~active
    assert idle.sum() > 2000 and c.sensor[idle, 2].max() == 0.0
    assert 0.02 < c.sensor[:, 2].mean() < 0.15  # contacts are rare but not absent
    q = c.sensor[:, :2]
    assert (q >= np.asarray(cfg.q_low) - 1e-12).all()
    assert (q <= np.asarray(cfg.q_high) + 1e-12).all()


def test_rooms_ranges_match_the_room_size():
    w = make_world("rooms", 1, sensor_noise=0.0)
    c = w.step(40000)
    cfg: RoomsConfig = w.config
    size = np.asarray(cfg.rooms)[c.config]
    r = c.sensor
    assert r.min() >= 0.0 and r.max() <= cfg.max_range + 1e-12
    vert = (r[:, 0] < cfg.max_range) & (r[:, 1] < cfg.max_range)
    horiz = (r[:, 2] < cfg.max_range) & (r[:, 3] < cfg.max_range)
    assert vert.mean() > 0.3 and horiz.mean() > 0.3
    np.testing.assert_allclose(r[vert, 0] + r[vert, 1], size[vert, 1], atol=1e-9)
    np.testing.assert_allclose(r[horiz, 2] + r[horiz, 3], size[horiz, 0], atol=1e-9)
    np.testing.assert_array_equal(c.d, size[:, 0])
    # the robot moves by its commands: |x step| follows |command| (a reflection flips
    # the sign of a step, not its size), within a stay and away from the range cap
    same = np.r_[False, c.config[1:] == c.config[:-1]] & vert & horiz
    same[1:] &= vert[:-1] & horiz[:-1]
    dx = np.diff(r[:, 2])  # the left range is x
    assert np.corrcoef(np.abs(dx[same[1:]]), np.abs(c.motor[1:, 0][same[1:]]))[0, 1] > 0.8


def test_rooms_kidnap_lands_inside_the_new_room():
    w = RoomsWorld(RoomsConfig(dwell=50.0, sensor_noise=0.0, max_range=10.0), seed=0)
    c = w.step(5000)
    size = np.asarray(w.config.rooms)[c.config]
    np.testing.assert_allclose(c.sensor[:, 0] + c.sensor[:, 1], size[:, 1], atol=1e-9)
    np.testing.assert_allclose(c.sensor[:, 2] + c.sensor[:, 3], size[:, 0], atol=1e-9)
    assert (np.diff(c.config) != 0).sum() > 60


def test_pendulum_mass_sets_the_engine_dynamics():
    pytest.importorskip("gymnasium")
    w = make_world("pendulum", 0, sensor_noise=0.0)
    c = w.step(4000)
    masses = np.asarray(w.config.masses)
    theta = np.arctan2(c.sensor[:, 1], c.sensor[:, 0])
    omega = c.sensor[:, 2]
    u = c.motor[:, 0]
    assert np.abs(u).max() <= 2.0 and len(np.unique(c.config)) == 3

    def predicted(m):  # Pendulum-v1: w' = w + (3 g / 2 l sin th + 3 / (m l^2) u) dt
        return np.clip(omega[:-1] + (15.0 * np.sin(theta[:-1]) + 3.0 / m * u[1:]) * 0.05, -8, 8)

    np.testing.assert_allclose(omega[1:], predicted(masses[c.config[1:]]), atol=1e-5)  # float32 obs
    wrong = masses[(c.config[1:] + 1) % 3]
    pushed = np.abs(u[1:]) > 0.5
    assert np.abs(omega[1:] - predicted(wrong))[pushed].min() > 0.005  # the mass matters
    # and the regime: the light pendulum swings faster than the heavy one
    speed = [np.abs(omega[c.config == i]).mean() for i in range(3)]
    assert speed[0] > speed[2]


def test_car_power_sets_the_engine_dynamics():
    pytest.importorskip("gymnasium")
    w = make_world("car", 0, noise=(0.0, 0.0))
    assert w.change_channels == (1,)
    c = w.step(4000)
    powers = np.asarray(w.config.powers)
    x, v, f = c.sensor[:, 0], c.sensor[:, 1], c.motor[:, 0]
    assert np.abs(f).max() <= 1.0 and len(np.unique(c.config)) == 3

    def predicted(p):  # MountainCarContinuous-v0: v' = v + f p - 0.0025 cos(3 x), clipped
        return np.clip(v[:-1] + f[1:] * p - 0.0025 * np.cos(3 * x[:-1]), -0.07, 0.07)

    free = (x[1:] > -1.2 + 1e-6) & (np.abs(v[1:]) < 0.07 - 1e-6)  # no wall, no speed cap
    np.testing.assert_allclose(v[1:][free], predicted(powers[c.config[1:]])[free], atol=1e-6)
    wrong = powers[(c.config[1:] + 1) % 3]
    pushed = free & (np.abs(f[1:]) > 0.5)
    assert np.median(np.abs(v[1:] - predicted(wrong))[pushed]) > 3e-4  # the power matters


def test_pendulum_without_gymnasium_names_the_extra(monkeypatch):
    monkeypatch.setitem(sys.modules, "gymnasium", None)  # import gymnasium -> ImportError
    with pytest.raises(ImportError, match=r"pip install -e '\.\[worlds\]'"):
        make_world("pendulum", 0)


def test_registry_names_every_world_and_rejects_bad_input():
    names = world_names()
    assert {"arm", "rooms", "pendulum", "translate5", "translate5-return"} <= set(names)
    assert make_world("translate5", 0).motor_kind == "position"
    assert make_world("translate5", 0).n_contexts == 5
    with pytest.raises(ValueError, match="unknown world 'bogus'"):
        make_world("bogus")
    with pytest.raises(ValueError, match="no parameter 'sigma_m'"):
        make_world("arm", 0, sigma_m=0.2)
    with pytest.raises(ValueError, match="at least 2 rooms"):
        make_world("rooms", 0, rooms=((2.0, 2.0),))
    with pytest.raises(ValueError, match="dwell"):
        make_world("arm", 0, dwell=0.5)
    with pytest.raises(ValueError, match="n must be >= 0"):
        make_world("arm", 0).step(-1)
