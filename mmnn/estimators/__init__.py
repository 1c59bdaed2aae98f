"""The decouplers an engineer would try first: observers and a model feedforward.

Each knows what mmnn's default decoupler knows — the measurement and the
mini's own model — and nothing else:

- :mod:`.dob`: a task-space disturbance observer with a Q-filter;
- :mod:`.tde`: time-delay estimation;
- :mod:`.eso`: a linear extended state observer (ADRC), per task axis;
- :mod:`.feedforward`: the macro's measured motion through the mini's own
  model;
- :mod:`.acceleration`: the macro's motion carried from its readings' age
  to the coming step (shared with the default decoupler).
"""

from .acceleration import AccelerationPredictor, predictor_weights
from .dob import DisturbanceObserver, DisturbanceObserverDecoupler, DOBSettings
from .eso import ESOSettings, ExtendedStateObserver, observer_matrices
from .feedforward import FeedforwardSettings, ModelFeedforward
from .tde import TDESettings, TimeDelayEstimator

__all__ = [
    "AccelerationPredictor",
    "DOBSettings",
    "DisturbanceObserver",
    "DisturbanceObserverDecoupler",
    "ESOSettings",
    "ExtendedStateObserver",
    "FeedforwardSettings",
    "ModelFeedforward",
    "TDESettings",
    "TimeDelayEstimator",
    "observer_matrices",
    "predictor_weights",
]
