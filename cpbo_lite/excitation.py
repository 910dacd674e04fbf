"""Randomised bang-bang excitation of the radiator valve (paper, Sec. 4.1.1).

"When the indoor temperature exceeds a prescribed upper bound, the radiator is switched off.
When it drops below a lower bound, it is switched on. When it lies in between, the valve
position is toggled randomly." The paper gives neither the bounds nor the toggle rate; the
defaults below are ours and are stated with their reasons.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True, kw_only=True)
class ExcitationSettings:
    """Settings of the randomised bang-bang valve controller.

    Attributes
    ----------
    lower_c : below this zone temperature [degC] the valve is forced open.
        Default 19 C: the baseline's night setback, so that the training data covers the
        test data's range (19-22 C) with a margin.
    upper_c : above this zone temperature [degC] the valve is forced closed.
        Default 24 C: two kelvin above the baseline's 22 C occupied setpoint.
    toggle_probability : probability per step of toggling the valve while the temperature is
        between the bounds [-]. Default 0.15 per 900 s step, i.e. a mean dwell of about
        1.7 h, slow enough for the zone to respond and fast enough to excite the dynamics of
        a few hours that the 10-step ARX must capture.
    seed : seed of the numpy random generator.
    """

    lower_c: float = 19.0
    upper_c: float = 24.0
    toggle_probability: float = 0.15
    seed: int = 0

    def __post_init__(self) -> None:
        if not np.isfinite(self.lower_c) or not np.isfinite(self.upper_c):
            raise ValueError(
                f"lower_c and upper_c must be finite, got {self.lower_c}, {self.upper_c}"
            )
        if not self.lower_c < self.upper_c:
            raise ValueError(
                f"lower_c must be < upper_c, got lower_c={self.lower_c}, upper_c={self.upper_c}"
            )
        if not 0.0 <= self.toggle_probability <= 1.0:
            raise ValueError(f"toggle_probability must be in [0, 1], got {self.toggle_probability}")


class RandomBangBang:
    """Stateful randomised bang-bang valve controller.

    Call it once per control step with the measured zone temperature; it returns the valve
    position to apply over the next step: 1 (fully open) or 0 (closed), as the paper's
    bang-bang. The valve is closed before the first call. The same seed gives the same valve
    sequence for the same temperatures.

    Parameters
    ----------
    settings : bounds, toggle probability and seed.
    """

    def __init__(self, settings: ExcitationSettings | None = None):
        self.settings = settings or ExcitationSettings()
        self.reset()

    def reset(self) -> None:
        """Restart the random generator from the seed, with the valve closed."""
        self._rng = np.random.default_rng(self.settings.seed)
        self._on = False

    def __call__(self, zone_temperature_c: float) -> float:
        """Valve position [-] for the next step given the zone temperature [degC]."""
        y = float(zone_temperature_c)
        if not np.isfinite(y):
            raise ValueError(f"zone_temperature_c must be finite, got {zone_temperature_c}")
        s = self.settings
        # draw every step so that the random stream does not depend on the temperature path
        toggle = self._rng.random() < s.toggle_probability
        if y > s.upper_c:
            self._on = False
        elif y < s.lower_c:
            self._on = True
        elif toggle:
            self._on = not self._on
        return 1.0 if self._on else 0.0
