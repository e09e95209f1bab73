"""Spaces: gymnasium.spaces.Box when gymnasium imports, else a small Box with its interface."""

import numpy as np

try:
    import gymnasium as _gym

    HAVE_GYMNASIUM = True
except ImportError:  # valverl runs without gymnasium
    _gym = None
    HAVE_GYMNASIUM = False


class FallbackBox:
    """A box [low, high] of a fixed shape and dtype, as gymnasium.spaces.Box describes one."""

    def __init__(self, low, high, shape=None, dtype=np.float32, seed=None):
        self.dtype = np.dtype(dtype)
        if shape is None:
            shape = np.shape(low) if np.ndim(low) else np.shape(high)
        self.shape = tuple(int(s) for s in shape)
        self.low = np.broadcast_to(np.asarray(low, dtype=self.dtype), self.shape).copy()
        self.high = np.broadcast_to(np.asarray(high, dtype=self.dtype), self.shape).copy()
        self._rng = np.random.default_rng(seed)

    def seed(self, seed=None):
        self._rng = np.random.default_rng(seed)
        return [seed]

    def sample(self):
        """Uniform in the box where it is bounded; normal where a side is infinite."""
        low = self.low.astype(np.float64)
        high = self.high.astype(np.float64)
        bounded = np.isfinite(low) & np.isfinite(high)
        out = self._rng.normal(size=self.shape)
        uniform = self._rng.uniform(np.where(bounded, low, 0.0), np.where(bounded, high, 1.0))
        out = np.where(bounded, uniform, out)
        out = np.where(np.isfinite(low) & ~np.isfinite(high), low + np.abs(out), out)
        out = np.where(~np.isfinite(low) & np.isfinite(high), high - np.abs(out), out)
        return out.astype(self.dtype)

    def contains(self, x):
        x = np.asarray(x)
        if x.shape != self.shape or not np.can_cast(x.dtype, self.dtype, casting="same_kind"):
            return False
        return bool(np.all(x >= self.low) and np.all(x <= self.high))

    __contains__ = contains

    def __repr__(self):
        return f"Box({self.low}, {self.high}, {self.shape}, {self.dtype})"

    def __eq__(self, other):
        return (
            isinstance(other, FallbackBox)
            and self.shape == other.shape
            and self.dtype == other.dtype
            and np.array_equal(self.low, other.low)
            and np.array_equal(self.high, other.high)
        )


def Box(low, high, shape=None, dtype=np.float32):
    """gymnasium.spaces.Box if gymnasium imports, else FallbackBox."""
    if HAVE_GYMNASIUM:
        return _gym.spaces.Box(low=low, high=high, shape=shape, dtype=dtype)
    return FallbackBox(low, high, shape=shape, dtype=dtype)
