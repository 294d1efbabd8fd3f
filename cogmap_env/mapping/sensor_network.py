"""The paper's neural sensor interpretation (section 2.1): a feed-forward network that maps
(s1, s2, theta, d) to P(occupied).

Inputs are scaled to [0, 1] by per-input ``low``/``high`` bounds (stored with the weights);
one layer of logistic hidden units, one logistic output; trained by stochastic gradient
descent on the cross-entropy, by default with the paper's settings: initial weights uniform
in +/-0.001, learning rate 0.01, momentum 0.01, weight decay 0.001, weights clipped to
magnitude 1.75 (the local-grid network, :func:`load_grid_network`, is trained with looser
ones: `baselines/train_sensor_network.py`). Weights are saved to / loaded from .npz without
pickles.

A network may code the no-echo reading apart (``no_echo``): a reading of the sonar's maximum
range (nothing echoed, possibly a wall lost to specular reflection) enters as ``no_echo`` m
instead of being clipped like a far echo, and may scale its log-odds (``gain``). As a sensor
model (``__call__``, ``log_odds``) the forward pass is compiled (numba) for the 196 cells of
one local-grid update, the hidden units' logistic function read from a table.
"""

from __future__ import annotations

from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numba
import numpy as np

from cogmap_env.robot import SONAR_MAX_RANGE, SONAR_MIN_RANGE

#: Fixed input bounds (s1 m, s2 m, theta rad, d m) for the [0, 1] scaling of a network trained
#: on local-grid cells: every cell centre lies within 0.76 m and 0.76 rad of its nearest sonar,
#: so readings beyond 1 m all mean "free up to the cell" and are clipped to 1 m. (With weights
#: capped at 1.75, scaling the readings over the full 5 m range blurs the echo edge: held-out
#: cross-entropy 0.59 instead of 0.49.)
INPUT_LOW = np.array([SONAR_MIN_RANGE, SONAR_MIN_RANGE, -0.8, 0.0])
INPUT_HIGH = np.array([1.0, 1.0, 0.8, 0.8])
#: With a no-echo code (SensorNetwork.no_echo), echo readings are clipped to FAR_ECHO m
#: ("free up to the cell" for every cell of the local grid) and a no-echo reading enters as
#: GRID_NO_ECHO m, apart from them (a wall lost to specular reflection gives no echo); the
#: input bounds of such a network.
FAR_ECHO = 1.0
GRID_NO_ECHO = 1.2
GRID_INPUT_HIGH = np.array([GRID_NO_ECHO, GRID_NO_ECHO, 0.8, 0.8])


def _sigmoid(z: np.ndarray) -> np.ndarray:
    return 1.0 / (1.0 + np.exp(-z))


def cross_entropy(p: np.ndarray, labels: np.ndarray) -> float:
    """Mean binary cross-entropy (nats) of probabilities ``p`` against 0/1 ``labels``."""
    p = np.clip(np.asarray(p, dtype=np.float64), 1e-7, 1 - 1e-7)
    y = np.asarray(labels, dtype=np.float64)
    return float(-np.mean(y * np.log(p) + (1 - y) * np.log(1 - p)))


#: Readings at or above this (m) are no-echo readings.
NO_ECHO_AT = SONAR_MAX_RANGE - 1e-6


@dataclass
class SensorNetwork:
    """Weights ``w1`` (H, 4), ``b1`` (H,), ``w2`` (H,), ``b2`` (scalar) and input bounds
    ``low``/``high`` (4,) in the units of (s1 m, s2 m, theta rad, d m).

    ``no_echo``: the value (m, above FAR_ECHO) a no-echo reading (>= NO_ECHO_AT) of s1 or s2
    enters as before the scaling, the echo readings being clipped to FAR_ECHO (None: every
    reading as it is, clipped to ``high`` by the scaling). ``gain``: the log-odds
    the network gives are multiplied by it (P = sigmoid(gain * z)); below 1 it discounts a
    reading that eq. (1) fuses with the next one, 100 ms later and mostly the same."""

    w1: np.ndarray
    b1: np.ndarray
    w2: np.ndarray
    b2: float
    low: np.ndarray
    high: np.ndarray
    no_echo: float | None = None
    gain: float = 1.0

    def normalise(self, inputs: np.ndarray) -> np.ndarray:
        """Inputs (N, 4) scaled to [0, 1] (clipped)."""
        x = np.array(inputs, dtype=np.float64, ndmin=2)
        if self.no_echo is not None:
            s = x[:, :2]
            x[:, :2] = np.where(s >= NO_ECHO_AT, self.no_echo, np.minimum(s, FAR_ECHO))
        x = (x - self.low) / (self.high - self.low)
        return np.clip(x, 0.0, 1.0)

    def predict(self, inputs: np.ndarray) -> np.ndarray:
        """P(occupied) (N,) for raw inputs (N, 4) = (s1, s2, theta, d)."""
        h = _sigmoid(self.normalise(inputs) @ self.w1.T + self.b1)
        return _sigmoid(self.gain * (h @ self.w2 + self.b2))

    def log_odds(self, inputs: np.ndarray) -> np.ndarray:
        """Log-odds of occupancy (N,), gain included, for raw inputs (N, 4) = (s1 m, s2 m,
        theta rad, d m), by the compiled forward pass (what LocalGrid adds by eq. (1))."""
        x = np.ascontiguousarray(inputs, dtype=np.float64).reshape(-1, 4)
        out = np.empty(x.shape[0])
        _forward(
            x, self.w1, self.b1, self.w2, float(self.b2), self.low, self.high,
            np.inf if self.no_echo is None else float(self.no_echo), float(self.gain), out,
        )  # fmt: skip
        return out

    def __call__(
        self, s1: np.ndarray, s2: np.ndarray, theta: np.ndarray, d: np.ndarray
    ) -> np.ndarray:
        """The network as a sensor model (see sensor_models.CellModel): P(occupied) of
        equal-shape (s1 m, s2 m, theta rad, d m) arrays, by the compiled forward pass."""
        d = np.asarray(d, dtype=np.float64)
        x = np.column_stack([np.ravel(v) for v in (s1, s2, theta, d)])
        return _sigmoid(self.log_odds(x)).reshape(d.shape)

    def save(self, path: str | Path) -> None:
        """Write the weights, input bounds, ``no_echo`` (nan when None) and ``gain`` to an
        .npz file."""
        np.savez(
            path, w1=self.w1, b1=self.b1, w2=self.w2, b2=np.array(self.b2),
            low=self.low, high=self.high,
            no_echo=np.array(np.nan if self.no_echo is None else self.no_echo),
            gain=np.array(float(self.gain)),
        )  # fmt: skip

    @classmethod
    def load(cls, path: str | Path) -> SensorNetwork:
        """Read a network written by :meth:`save` (no pickles; a file without ``no_echo``
        codes no-echo readings like far echoes, one without ``gain`` has gain 1)."""
        with np.load(path, allow_pickle=False) as z:
            no_echo = float(z["no_echo"]) if "no_echo" in z.files else np.nan
            gain = float(z["gain"]) if "gain" in z.files else 1.0
            keys = ("w1", "b1", "w2", "low", "high")
            arr = {k: np.ascontiguousarray(z[k], np.float64) for k in keys}
            return cls(
                arr["w1"],
                arr["b1"],
                arr["w2"],
                float(z["b2"]),
                arr["low"],
                arr["high"],
                None if np.isnan(no_echo) else no_echo,
                gain,
            )


#: The compiled forward pass reads the logistic function of the hidden units from a table:
#: LOGISTIC_POINTS + 1 values over [-LOGISTIC_SPAN, LOGISTIC_SPAN], linearly interpolated
#: (within 2e-5 of it; saturated beyond), which costs less than an exp per unit and cell.
LOGISTIC_SPAN = 16.0
LOGISTIC_POINTS = 2048
_LOGISTIC = _sigmoid(np.linspace(-LOGISTIC_SPAN, LOGISTIC_SPAN, LOGISTIC_POINTS + 1))


@numba.njit(cache=True, fastmath=True)
def _forward(x, w1, b1, w2, b2, low, high, no_echo, gain, out):
    """Log-odds ``gain * z`` of each row of raw inputs ``x`` (N, 4) (see normalise);
    no-echo readings (>= NO_ECHO_AT) enter as ``no_echo``, the others clipped to FAR_ECHO,
    unless ``no_echo`` is inf."""
    n_h = w1.shape[0]
    lut = _LOGISTIC
    top = lut.shape[0] - 1
    per_unit = top / (2.0 * LOGISTIC_SPAN)
    v = np.empty(4)
    for i in range(x.shape[0]):
        for m in range(4):
            u = x[i, m]
            if m < 2 and no_echo < np.inf:
                u = no_echo if u >= SONAR_MAX_RANGE - 1e-6 else min(u, FAR_ECHO)
            v[m] = min(1.0, max(0.0, (u - low[m]) / (high[m] - low[m])))
        z = b2
        for j in range(n_h):
            a = b1[j] + w1[j, 0] * v[0] + w1[j, 1] * v[1] + w1[j, 2] * v[2] + w1[j, 3] * v[3]
            t = (a + LOGISTIC_SPAN) * per_unit
            if t <= 0.0:
                h = lut[0]
            elif t >= top:
                h = lut[top]
            else:
                k = int(t)
                h = lut[k] + (t - k) * (lut[k + 1] - lut[k])
            z += w2[j] * h
        out[i] = gain * z


@numba.njit(cache=True)
def _sgd(x, y, order, w1, b1, w2, b2, lr, momentum, decay, clip, batch):
    n_h, n_in = w1.shape
    vw1 = np.zeros_like(w1)
    vb1 = np.zeros_like(b1)
    vw2 = np.zeros_like(w2)
    vb2 = 0.0
    gw1 = np.zeros_like(w1)
    gb1 = np.zeros_like(b1)
    gw2 = np.zeros_like(w2)
    h = np.zeros(n_h)
    for epoch in range(order.shape[0]):
        for start in range(0, order.shape[1], batch):
            stop = min(start + batch, order.shape[1])
            gw1[:] = 0.0
            gb1[:] = 0.0
            gw2[:] = 0.0
            gb2 = 0.0
            for k in range(start, stop):
                i = order[epoch, k]
                z = b2[0]
                for j in range(n_h):
                    a = b1[j]
                    for m in range(n_in):
                        a += w1[j, m] * x[i, m]
                    h[j] = 1.0 / (1.0 + np.exp(-a))
                    z += w2[j] * h[j]
                delta = 1.0 / (1.0 + np.exp(-z)) - y[i]
                gb2 += delta
                for j in range(n_h):
                    gw2[j] += delta * h[j]
                    dh = delta * w2[j] * h[j] * (1.0 - h[j])
                    gb1[j] += dh
                    for m in range(n_in):
                        gw1[j, m] += dh * x[i, m]
            inv = 1.0 / (stop - start)
            for j in range(n_h):
                for m in range(n_in):
                    vw1[j, m] = momentum * vw1[j, m] - lr * (gw1[j, m] * inv + decay * w1[j, m])
                    w1[j, m] = min(clip, max(-clip, w1[j, m] + vw1[j, m]))
                vb1[j] = momentum * vb1[j] - lr * gb1[j] * inv
                b1[j] = min(clip, max(-clip, b1[j] + vb1[j]))
                vw2[j] = momentum * vw2[j] - lr * (gw2[j] * inv + decay * w2[j])
                w2[j] = min(clip, max(-clip, w2[j] + vw2[j]))
            vb2 = momentum * vb2 - lr * gb2 * inv
            b2[0] = min(clip, max(-clip, b2[0] + vb2))


def train(
    inputs: np.ndarray,
    labels: np.ndarray,
    hidden: int = 8,
    epochs: int = 20,
    seed: int = 0,
    batch_size: int = 1,
    lr: float = 0.01,
    momentum: float = 0.01,
    decay: float = 0.001,
    clip: float = 1.75,
    init: float = 0.001,
    low: np.ndarray | None = None,
    high: np.ndarray | None = None,
    no_echo: float | None = None,
) -> SensorNetwork:
    """Train a network on raw ``inputs`` (N, 4) and targets ``labels`` (N,) in [0, 1]
    (0/1, or 0.5 for "no information").

    SGD over shuffled samples (``batch_size`` 1: online, the paper's way), reproducible
    from ``seed``. ``low``/``high``: input bounds for the [0, 1] scaling (default: the
    inputs' min and max). ``no_echo``: see :class:`SensorNetwork`. Weight decay applies to
    weights, not biases; all parameters are clipped to ``+/-clip``.
    """
    x_raw = np.asarray(inputs, dtype=np.float64)
    y = np.asarray(labels, dtype=np.float64)
    lo = x_raw.min(axis=0) if low is None else np.asarray(low, dtype=np.float64)
    hi = x_raw.max(axis=0) if high is None else np.asarray(high, dtype=np.float64)
    hi = np.where(hi > lo, hi, lo + 1.0)
    rng = np.random.default_rng(seed)
    net = SensorNetwork(
        rng.uniform(-init, init, (hidden, 4)),
        rng.uniform(-init, init, hidden),
        rng.uniform(-init, init, hidden),
        0.0,
        lo,
        hi,
        no_echo,
    )
    b2 = np.array([rng.uniform(-init, init)])
    order = np.array([rng.permutation(len(y)) for _ in range(epochs)]).reshape(epochs, len(y))
    x = net.normalise(x_raw)
    _sgd(x, y, order, net.w1, net.b1, net.w2, b2, lr, momentum, decay, clip, batch_size)
    net.b2 = float(b2[0])
    return net


def roc_auc(scores: np.ndarray, labels: np.ndarray) -> float:
    """Area under the ROC curve of ``scores`` for 0/1 ``labels`` (Mann-Whitney U, ties
    counted half); 0.5 for a score that carries no information."""
    from scipy.stats import rankdata

    y = np.asarray(labels).astype(bool)
    n_pos, n_neg = int(y.sum()), int((~y).sum())
    if n_pos == 0 or n_neg == 0:
        raise ValueError("roc_auc needs both classes")
    ranks = rankdata(np.asarray(scores, dtype=np.float64))
    return float((ranks[y].sum() - n_pos * (n_pos + 1) / 2) / (n_pos * n_neg))


def _shipped(name: str) -> SensorNetwork:
    with resources.as_file(resources.files("cogmap_env") / "data" / name) as p:
        return SensorNetwork.load(p)


def load_default() -> SensorNetwork:
    """The first network shipped with the package (``cogmap_env/data/sensor_network.npz``:
    targets the cells' true occupancy, behind the echo included; the paper's SGD settings;
    no-echo readings as far echoes), the model of the env's
    `cogmap_env.metric.network_model`. For the local grid see :func:`load_grid_network`."""
    return _shipped("sensor_network.npz")


def load_grid_network() -> SensorNetwork:
    """The local-grid network shipped with the package
    (``cogmap_env/data/grid_sensor_network.npz``, trained by
    ``baselines/train_sensor_network.py`` with its defaults: line-of-sight targets, no-echo
    readings coded apart, log-odds gain for eq. (1)): the paper agent's and CognitiveMap's
    ``"network"`` sensor model."""
    return _shipped("grid_sensor_network.npz")


def _inside(xy: np.ndarray, poly: np.ndarray) -> np.ndarray:
    """Whether points (N, 2) lie inside the convex polygon ``poly`` (M, 2)."""
    a, b = poly, np.roll(poly, -1, axis=0)
    cross = (b[:, 0] - a[:, 0]) * (xy[:, None, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (
        xy[:, None, 0] - a[:, 0]
    )
    return np.all(cross >= 0, axis=1) | np.all(cross <= 0, axis=1)
