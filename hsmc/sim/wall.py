"""The wall world of the paper: a turnable robot with one laser range sensor facing a wall.

Pure and seeded. Each quantity has its own random stream (spawned from one seed), so
the samples do not depend on how the caller chunks the run: ``step(10)`` twice equals
``step(20)`` once.

The motor is a reflecting Gaussian random walk. Reflection is computed by folding the
free (unconstrained) walk into the interval, which is exact in distribution and lets
a chunk of steps be generated with one ``cumsum``.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

__all__ = ["WorldConfig", "WallWorld", "Chunk", "PRESETS", "preset", "parse_phases"]

DEG = np.pi / 180.0


@dataclass(frozen=True)
class WorldConfig:
    """Parameters of the wall world. ``distances``/``angles`` form a grid of configurations
    (discrete scenarios); ``continuous`` makes the distance a clipped Gaussian walk instead."""

    distances: tuple[float, ...] = (1.0, 1.5, 2.0, 2.5, 3.0)
    angles: tuple[float, ...] = (0.0,)  # wall normal angle phi, radians
    continuous: bool = False
    distance_range: tuple[float, float] = (1.0, 3.0)
    sigma_d: float = 0.3  # continuous distance step, metres
    motor_range: tuple[float, float] = (-60 * DEG, 60 * DEG)
    sigma_m: float = 0.5  # motor step, radians
    sigma_s: float = 0.01  # sensor noise, metres
    rho_max: float = 6.0
    p_change: float = 0.1
    dt: float = 0.01
    # schedule: (steps, active configuration indices) per phase; the last phase lasts
    # forever. Empty: every configuration is active throughout.
    phases: tuple[tuple[int, tuple[int, ...]], ...] = ()

    def __post_init__(self) -> None:
        lo, hi = self.motor_range
        if not hi > lo:
            raise ValueError("motor_range must be increasing")
        if not 0.0 <= self.p_change <= 1.0:
            raise ValueError("p_change must be in [0, 1]")
        if self.continuous:
            if not self.distance_range[1] > self.distance_range[0]:
                raise ValueError("distance_range must be increasing")
        elif not self.distances or not self.angles:
            raise ValueError("a discrete world needs at least one distance and one angle")
        if self.phases and self.continuous:
            raise ValueError("phases need a discrete world (continuous=False)")
        for steps, active in self.phases:
            if int(steps) < 1 or not active:
                raise ValueError("each phase needs steps >= 1 and at least one configuration")
            bad = [c for c in active if not 0 <= int(c) < self.n_configs]
            if bad:
                raise ValueError(f"phase configuration {bad[0]} is not in 0..{self.n_configs - 1}")

    def phase_starts(self) -> np.ndarray:
        """First step of every phase after the first."""
        return np.cumsum([int(s) for s, _ in self.phases])[:-1].astype(np.int64)

    def active_sets(self) -> list[np.ndarray]:
        """Active configuration indices of each phase (one set of all when no phases)."""
        if not self.phases:
            return [np.arange(self.n_configs)]
        return [np.array(sorted({int(c) for c in a}), dtype=np.int64) for _, a in self.phases]

    @property
    def n_configs(self) -> int:
        """Number of discrete configurations (0 for the continuous world)."""
        return 0 if self.continuous else len(self.distances) * len(self.angles)

    def config_table(self) -> np.ndarray:
        """(n_configs, 2) array of (d, phi), distance-major."""
        d, a = np.meshgrid(self.distances, self.angles, indexing="ij")
        return np.column_stack([d.ravel(), a.ravel()])


def parse_phases(text: str) -> tuple[tuple[int, tuple[int, ...]], ...]:
    """``"40000:0,1,2;40000:0-4"`` -> ((40000, (0, 1, 2)), (40000, (0, 1, 2, 3, 4)))."""
    out = []
    for part in filter(None, (p.strip() for p in text.split(";"))):
        steps, sep, active = part.partition(":")
        try:
            if not sep:
                raise ValueError
            idx: list[int] = []
            for item in active.split(","):
                a, dash, b = item.strip().partition("-")
                idx.extend(range(int(a), int(b) + 1) if dash else [int(a)])
            out.append((int(steps), tuple(idx)))
        except ValueError:
            raise ValueError(f"bad phase {part!r}: use STEPS:I,J,K-L (e.g. 40000:0-4)") from None
    if not out:
        raise ValueError("no phases given (e.g. '40000:0,1,2;40000:0-4')")
    return tuple(out)


PRESETS: dict[str, WorldConfig] = {
    "translate5": WorldConfig(),
    "translate-continuous": WorldConfig(continuous=True),
    "translate-rotate-3x2": WorldConfig(distances=(1.5, 2.0, 2.5), angles=(-20 * DEG, 20 * DEG)),
    # open world: one and two walls, walls that appear, walls that leave and come back
    "translate1": WorldConfig(distances=(2.0,)),
    "translate2": WorldConfig(distances=(1.0, 1.5)),
    "translate2-far": WorldConfig(distances=(1.0, 3.0)),
    "translate5-appear": WorldConfig(phases=parse_phases("40000:0,1,2;40000:0-4")),
    "translate5-return": WorldConfig(
        distances=(1.0, 1.5, 2.0, 2.5), phases=parse_phases("30000:0,1;60000:2,3;30000:0,1")),
}


def preset(name: str, **overrides: object) -> WorldConfig:
    """A named scenario with any parameter overridden (``preset("translate5", sigma_m=0.25)``)."""
    try:
        base = PRESETS[name]
    except KeyError:
        raise ValueError(f"unknown scenario {name!r}; choose from {sorted(PRESETS)}") from None
    return replace(base, **overrides) if overrides else base


@dataclass(frozen=True)
class Chunk:
    """Consecutive steps: what the robot senses, and separately the ground truth."""

    seq: np.ndarray  # (n,) int64
    t: np.ndarray  # (n,) float64 seconds
    motor: np.ndarray  # (n, 1)
    sensor: np.ndarray  # (n, 1)
    config: np.ndarray  # (n,) int64 configuration / context index (-1: continuous world)
    d: np.ndarray  # (n,) wall distance; other worlds: the context's physical parameter
    phi: np.ndarray  # (n,) wall normal angle (0 in the other worlds)

    def __len__(self) -> int:
        return len(self.seq)


def fold(x: np.ndarray, lo: float, hi: float) -> np.ndarray:
    """Map a free walk into [lo, hi] by reflection at both ends."""
    width = hi - lo
    y = np.mod(x - lo, 2 * width)
    return lo + np.where(y > width, 2 * width - y, y)


def laser_range(theta: np.ndarray, d: np.ndarray, phi: np.ndarray, rho_max: float) -> np.ndarray:
    """Noise-free range along heading theta to the wall line at distance d, normal angle phi."""
    c = np.cos(theta - phi)
    with np.errstate(divide="ignore"):
        rho = np.where(c > 1e-9, d / np.where(c > 1e-9, c, 1.0), np.inf)
    return np.minimum(rho, rho_max)


@dataclass
class WallWorld:
    """A seeded, chunk-invariant stream of wall-world steps."""

    config: WorldConfig = field(default_factory=WorldConfig)
    seed: int = 0
    motor_kind = "position"  # the sensor is a function of the motor (the heading)
    change_channels = ()  # no rate channels: the motor is a position

    @property
    def n_contexts(self) -> int:
        """Number of configurations (0 in the continuous world: no discrete context)."""
        return self.config.n_configs

    def __post_init__(self) -> None:
        streams = np.random.SeedSequence(self.seed).spawn(5)
        self._rng_motor, self._rng_switch, self._rng_config, self._rng_noise, init = (
            np.random.default_rng(s) for s in streams
        )
        cfg = self.config
        lo, hi = cfg.motor_range
        self._free_theta = float(init.uniform(lo, hi))
        if cfg.continuous:
            self._d = float(init.uniform(*cfg.distance_range))
            self._config = -1
        else:
            first = cfg.active_sets()[0]
            self._config = int(first[init.integers(len(first))])
        self._seq = 0

    def step(self, n: int) -> Chunk:
        """Advance n steps and return them."""
        if n < 0:
            raise ValueError("n must be >= 0")
        cfg = self.config
        lo, hi = cfg.motor_range
        free = self._free_theta + np.cumsum(self._rng_motor.normal(0.0, cfg.sigma_m, n))
        if n:
            self._free_theta = float(free[-1])
        theta = fold(free, lo, hi)
        change = self._rng_switch.random(n) < cfg.p_change
        if cfg.continuous:
            steps = self._rng_config.normal(0.0, cfg.sigma_d, n)
            d = np.empty(n)
            cur = self._d
            dlo, dhi = cfg.distance_range
            for i in range(n):  # sequential clip; cheap (one float op a step)
                if change[i]:
                    cur = min(max(cur + steps[i], dlo), dhi)
                d[i] = cur
            self._d = cur
            phi = np.zeros(n)
            config = np.full(n, -1, dtype=np.int64)
        else:
            seq0 = self._seq
            if cfg.phases:  # a switch draws from the active set of its phase
                change, draws = self._scheduled(change, seq0, n)
            else:
                draws = self._rng_config.integers(cfg.n_configs, size=n)
            idx = np.where(change, np.arange(n), -1)
            np.maximum.accumulate(idx, out=idx)
            config = np.where(idx >= 0, draws[np.maximum(idx, 0)], self._config).astype(np.int64)
            if n:
                self._config = int(config[-1])
            table = cfg.config_table()
            d, phi = table[config, 0], table[config, 1]
        rho = laser_range(theta, d, phi, cfg.rho_max)
        rho = rho + self._rng_noise.normal(0.0, cfg.sigma_s, n)
        seq = np.arange(self._seq, self._seq + n, dtype=np.int64)
        self._seq += n
        return Chunk(
            seq=seq,
            t=seq * cfg.dt,
            motor=theta[:, None],
            sensor=rho[:, None],
            config=config,
            d=np.asarray(d, dtype=float),
            phi=np.asarray(phi, dtype=float),
        )

    def _scheduled(self, change: np.ndarray, seq0: int, n: int):
        """Switches and their draws under a phase schedule: the world switches at every
        phase start (to a configuration of the new active set) and otherwise as usual."""
        cfg = self.config
        seq = seq0 + np.arange(n)
        starts = cfg.phase_starts()
        phase = np.searchsorted(starts, seq, side="right")
        change = change | np.isin(seq, starts)
        u = self._rng_config.random(n)
        sets = cfg.active_sets()
        sizes = np.array([len(a) for a in sets])
        pick = np.minimum((u * sizes[phase]).astype(np.int64), sizes[phase] - 1)
        table = np.full((len(sets), int(sizes.max())), -1, dtype=np.int64)
        for i, a in enumerate(sets):
            table[i, : len(a)] = a
        return change, table[phase, pick]
