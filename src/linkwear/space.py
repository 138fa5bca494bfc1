"""DesignSpace: which link lengths vary, their box, and the baseline; adapters to pymoo bounds and SALib problems."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import validate
from .errors import InvalidInputError
from .mechanism import Mechanism, load_mechanism


def check_box(fraction) -> float:
    """The box half-width ``fraction`` [-] relative to each baseline length, checked to lie in (0, 1).

    The one check of a box half-width (:class:`DesignSpace`, the optimisation study's configuration); the error
    names the parameter ``box``.
    """
    return validate.real("box", fraction, low=0.0, high=1.0, open_low=True, open_high=True, unit="-")


@dataclass(frozen=True)
class DesignSpace:
    """A box of link lengths about a baseline design; the other links stay at the baseline.

    Attributes
    ----------
    mechanism : Mechanism
    variables : tuple of str, the link names that vary
    lower, upper : ndarray, shape (n_var,) [m]
    baseline : ndarray, shape (n_length,) [m], every link's baseline length
    """

    mechanism: Mechanism
    variables: tuple
    lower: np.ndarray
    upper: np.ndarray
    baseline: np.ndarray

    @classmethod
    def around(cls, mechanism, variables=None, fraction: float = 0.30, baseline=None) -> DesignSpace:
        """The box baseline x (1 ± fraction) over ``variables`` (default: every link).

        Parameters
        ----------
        fraction : float [-], half-width of the box relative to each baseline length, in (0, 1)
        baseline : ndarray, shape (n_length,) [m]; default: the mechanism's default lengths
        """
        mech = load_mechanism(mechanism)
        names = tuple(variables) if variables is not None else mech.length_names
        for name in names:
            if name not in mech.length_names:
                raise InvalidInputError(
                    f"Unknown design variable {name!r}; the links of {mech.name!r} are {', '.join(mech.length_names)}."
                )
        if len(set(names)) != len(names) or not names:
            raise InvalidInputError(f"The design variables must be distinct link names; got {list(names)!r}.")
        fraction = check_box(fraction)
        base = mech.default_lengths() if baseline is None else np.asarray(baseline, dtype=float)
        idx = [mech.length_names.index(n) for n in names]
        return cls(mech, names, base[idx] * (1 - fraction), base[idx] * (1 + fraction), base)

    @property
    def n_var(self) -> int:
        return len(self.variables)

    @property
    def index(self) -> np.ndarray:
        """Positions of the variables among the mechanism's links."""
        return np.array([self.mechanism.length_names.index(n) for n in self.variables])

    @property
    def x_baseline(self) -> np.ndarray:
        """The baseline's variable values, shape (n_var,) [m]."""
        return self.baseline[self.index]

    def lengths(self, x: np.ndarray) -> np.ndarray:
        """Full link lengths from variable values: shape (n, n_var) -> (n, n_length) [m]."""
        x = np.atleast_2d(np.asarray(x, dtype=float))
        full = np.repeat(self.baseline[None, :], x.shape[0], axis=0)
        full[:, self.index] = x
        return full

    def pymoo_bounds(self) -> tuple:
        """``(xl, xu)`` for a pymoo Problem."""
        return self.lower.copy(), self.upper.copy()

    def salib_problem(self) -> dict:
        """The SALib problem dict over this box."""
        return {
            "num_vars": self.n_var,
            "names": list(self.variables),
            "bounds": [[float(a), float(b)] for a, b in zip(self.lower, self.upper, strict=True)],
        }
