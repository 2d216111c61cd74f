"""The leg's sensors as the filters see them: the position and pressure transducers'
noise and the unmeasured shock force as process noise (Rn and Qn of a Kalman filter).

A generic sensor model, below the LQG design and the controllers that both use it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rbs_base.errors import DesignError


@dataclass(frozen=True)
class SensorNoise:
    """Noise model of the Kalman filter (Rn from the transducers, Qn from the shock).

    Attributes
    ----------
    position_accuracy : float
        Position transducer accuracy, m (paper Sec. 6: TMI 0250 linearity 30 um).
    pressure_accuracy : float
        Pressure transducer accuracy, Pa (paper Sec. 6: PRW +/-0.2 % of 350 bar FS =
        70 kPa).
    sigmas : float
        How many standard deviations an accuracy figure is (assumption: 3, docs/model.md
        5; the datasheets do not say).
    shock_force_std : float
        Standard deviation of the unmeasured shock force, N, held over each sample
        (assumption: 1 kN, the shock of the paper's Figs. 11-16). Qn = its square.
    """

    position_accuracy: float = 30e-6
    pressure_accuracy: float = 0.002 * 35e6
    sigmas: float = 3.0
    shock_force_std: float = 1000.0

    def __post_init__(self) -> None:
        what = {"position_accuracy": "position transducer accuracy (m)",
                "pressure_accuracy": "pressure transducer accuracy (Pa)",
                "sigmas": "standard deviations per datasheet accuracy (--sigmas)",
                "shock_force_std": "shock force standard deviation (N, --shock-std)"}
        for name, desc in what.items():
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and np.isfinite(v) and v > 0):
                raise DesignError(f"{desc} = {v!r} must be finite and > 0")

    @property
    def position_std(self) -> float:
        """Position noise standard deviation, m."""
        return self.position_accuracy / self.sigmas

    @property
    def pressure_std(self) -> float:
        """Pressure noise standard deviation, Pa."""
        return self.pressure_accuracy / self.sigmas

    def Rn_SI(self) -> np.ndarray:
        """Rn = diag(sigma_y^2, sigma_p^2), m^2 and Pa^2 (Eq. 72)."""
        return np.diag([self.position_std**2, self.pressure_std**2])

    def Qn_SI(self) -> np.ndarray:
        """Qn = sigma_F^2, N^2 (one process-noise input: the shock force)."""
        return np.array([[self.shock_force_std**2]])


__all__ = ["SensorNoise"]
