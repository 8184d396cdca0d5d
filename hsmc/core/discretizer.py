"""The learner's state space: what a sample becomes before any graph is built.

Two kinds of motor channel need two discretizations:

* ``motor="position"`` (the paper's wall): the sensor reading is a function of the motor
  position in a context, so one prototype of the joint (motor, sensor) vector is a point
  of a sensorimotor manifold, and a context is a chain over such points.
* ``motor="command"`` (a velocity, a torque): the next sensor reading follows from the
  current sensor state *and* the command, and the next command says nothing about the
  context. The sensor vector gets its own prototypes (``n_prototypes`` of them, the
  states a context predicts) and the command its own (``n_commands``). A state of the
  sequence is the pair (sensor state s, command u), numbered ``s * n_commands + u``; a
  context predicts the next *sensor* state from it, P(s' | s, u, c), so its model is a
  law of how the world answers a command, not a map of where commands happen to go.

With ``n_commands == 1`` the two coincide (``row == state``), and every model below is the
one of the position mode; that is how the rest of the code stays one code path.
"""

from __future__ import annotations

import numpy as np

from .prototypes import Prototypes

__all__ = ["Discretizer", "check_channels", "row_neighbours", "sensor_changes"]


def check_channels(channels: tuple[int, ...], n_sensor: int) -> None:
    """ValueError unless every declared change channel is a sensor column."""
    bad = [c for c in channels if c >= n_sensor]
    if bad:
        raise ValueError(f"change_channels: channel {bad[0]} but the sensor has {n_sensor} "
                         f"channels (0..{n_sensor - 1}); declare channels of this stream")


def sensor_changes(sensor: np.ndarray, channels: tuple[int, ...],
                   last: np.ndarray | None) -> tuple[np.ndarray, np.ndarray | None]:
    """The change of each declared channel since the previous sample, (n, len(channels)),
    and the new last values. These columns join the sensor vector the prototypes
    discretize: under a torque the law of a context is how a velocity changes, and that
    change is often far below what prototypes spread over the velocity's whole range
    resolve; scaled on its own, it gets a resolution of its own. The stream's first
    sample has no previous one: its change is 0. ``last`` carries across batches, so
    the columns do not depend on how the stream is cut."""
    if not channels:
        return sensor[:, :0], last
    v = sensor[:, list(channels)]
    prev = v[:1] if last is None else last[None, :]
    return np.diff(v, axis=0, prepend=prev), v[-1].copy()


def row_neighbours(sensor_nbrs: np.ndarray, commands: int) -> np.ndarray:
    """Neighbour rows of each (state, command) row: every command from the state itself
    and from its nearest sensor prototypes, the row itself excluded (so pooling stays
    leave-one-out). A row has few counts of its own; what it backs off to first is how
    the world moves on from nearby readings whatever the command, which keeps a single
    context's prediction local instead of falling back to its whole occupancy (the
    fallback that makes splitting a context look like a better model). ``sensor_nbrs``
    (S, m) -> (S * commands, (m + 1) * commands - 1)."""
    if commands == 1:
        return sensor_nbrs
    n, m = sensor_nbrs.shape
    u = commands
    near = np.hstack([np.arange(n)[:, None], sensor_nbrs])  # (S, m + 1), itself first
    rows = (near[:, :, None] * u + np.arange(u)[None, None, :]).reshape(n, -1)  # (S, (m+1)u)
    out = np.empty((n * u, (m + 1) * u - 1), dtype=np.int64)
    for c in range(u):  # drop the row itself: column c of the state's own block
        out[c::u] = np.delete(rows, c, axis=1)
    return out


class Discretizer:
    """Sample -> state index, in either motor mode. Holds one :class:`Prototypes` over
    the joint vector (position), or one over the sensor and one over the command."""

    def __init__(self, n_states: int, commands: int, *, seed: int, novelty: float,
                 scale_decay: float, clip: float = 0.0, settle: int = 0,
                 follow: float = 0.0, moved_usage: str = "one") -> None:
        self.n_states = int(n_states)  # states a context predicts (columns of its model)
        self.commands = int(commands)  # 1: position mode
        self.n_motor = 0  # motor columns of a sample (known at the warm-up)
        self.sensor = Prototypes(n_states, seed=seed, novelty=novelty, scale_decay=scale_decay,
                                 clip=clip, settle=settle, follow=follow,
                                 moved_usage=moved_usage)
        self.command = (Prototypes(commands, seed=seed, novelty=0.0, scale_decay=scale_decay,
                                   clip=clip) if commands > 1 else None)

    @property
    def n_rows(self) -> int:
        """States of the sequence (rows of a context's model)."""
        return self.n_states * self.commands

    @property
    def ready(self) -> bool:
        return self.sensor.ready

    # the sensorimotor space the contexts live in (signatures, views, neighbours)
    @property
    def centers(self) -> np.ndarray:
        return self.sensor.centers

    @property
    def scale(self) -> np.ndarray:
        return self.sensor.scale

    @property
    def typical(self) -> float:
        return self.sensor.typical

    @property
    def moved(self) -> int:
        """Sensor prototypes moved to novel regions so far."""
        return self.sensor.moved

    def _split(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return x[:, : self.n_motor], x[:, self.n_motor :]

    def fit_warmup(self, x: np.ndarray, n_motor: int) -> None:
        """Seed the prototypes from the warm-up samples (rows: motor then sensor)."""
        self.n_motor = int(n_motor)
        if self.command is None:
            self.sensor.fit_warmup(x)
            return
        m, s = self._split(x)
        self.sensor.fit_warmup(s)
        self.command.fit_warmup(m)

    def classify(self, x: np.ndarray) -> np.ndarray:
        """State index of each raw sample."""
        if self.command is None:
            return self.sensor.classify(x)
        m, s = self._split(x)
        return self.sensor.classify(s) * self.commands + self.command.classify(m)

    def dest(self, states: np.ndarray) -> np.ndarray:
        """The sensor state of each state index (what a context predicts)."""
        return states // self.commands if self.commands > 1 else states

    def neighbours(self, m: int) -> np.ndarray:
        """(n_states, m) nearest sensor prototypes of each, for the back-off of a
        context's transition rows (with commands the rows that pool are given by
        :func:`row_neighbours` of these; the models compute it without expanding)."""
        return self.sensor.neighbours(m)

    def update(self, x: np.ndarray, states: np.ndarray) -> dict[int, int]:
        """One block of prototype updates. Returns moved state indices {old: new}: a
        sensor prototype that moved to a novel region hands its rows (under every
        command) to the prototype now covering its old place."""
        if self.command is None:
            return self.sensor.update(x, states)
        m, s = self._split(x)
        moved = self.sensor.update(s, states // self.commands)
        self.command.update(m, states % self.commands)
        u = self.commands
        return {a * u + c: b * u + c for a, b in moved.items() for c in range(u)}

    def state_dict(self) -> dict[str, np.ndarray]:
        out = dict(self.sensor.state_dict())
        if self.command is not None:
            out.update({f"cmd.{k}": v for k, v in self.command.state_dict().items()})
        return out

    def load_state(self, d: dict[str, np.ndarray], n_motor: int) -> None:
        self.n_motor = int(n_motor)
        self.sensor.load_state({k: v for k, v in d.items() if not k.startswith("cmd.")})
        if self.command is not None:
            self.command.load_state({k[4:]: v for k, v in d.items() if k.startswith("cmd.")})
