"""balance-pin: human standing balance as a double inverted pendulum on Pinocchio.

Angle conventions: the thesis's ABSOLUTE angles (θ1, θ2) from the upward vertical
at the public linearize/LQR boundary by default; Pinocchio's RELATIVE joint angles
q = (θ1, θ2 - θ1) inside :class:`BalanceModel`. SI units throughout.
"""

from .anthropometry import Subject
from .coordinates import absolute_to_relative, relative_to_absolute
from .errors import (BalancePinError, ControllabilityError, ParameterError, ShapeError,
                     UnknownNameError)
from .linearize import LinearSystem, linearize
from .lqr import THESIS_Q, THESIS_R, LQRDesign, lqr
from .model import ACTUATIONS, HIP_SPRINGS, BalanceModel
from .models import MODELS, load
from .result import SimulationResult
from .simulate import simulate

__version__ = "0.1.0"

__all__ = [
    "Subject", "BalanceModel", "ACTUATIONS", "HIP_SPRINGS", "MODELS", "load",
    "LinearSystem", "linearize", "simulate", "SimulationResult", "LQRDesign", "lqr", "THESIS_Q", "THESIS_R",
    "absolute_to_relative", "relative_to_absolute",
    "BalancePinError", "ParameterError", "UnknownNameError", "ShapeError", "ControllabilityError",
]
