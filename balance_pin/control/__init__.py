"""Controllers: callables ``controller(t, x) -> u`` on the ABSOLUTE state.

Every controller takes the thesis's absolute state x = (θ1, θ2, θ̇1, θ̇2) (rad,
rad/s) and time t (s), and returns the input u, shape (nu,), in N·m for the
model's actuation. The simulator saturates u at its torque limits; controllers that
plan with the bounds ('mpc', 'energy-lqr') also take a ``torque_limit`` option
(:func:`with_torque_limit` adds it for a name).
``make_controller(name, model, **options)`` builds one by name; :data:`CONTROLLERS`
lists the names.
"""

from .base import CONTROLLERS, Controller, ZeroController, make_controller, register, with_torque_limit
from .lqr import LQRController
from .energy import EnergyLQRController, ThesisEnergyController  # registers 'thesis-energy', 'energy-lqr'
from .mpc import MPCController  # registers 'mpc'

__all__ = ["Controller", "ZeroController", "LQRController", "CONTROLLERS", "make_controller", "register",
           "with_torque_limit"]
