"""Exceptions raised by balance-pin.

Every error a user can trigger with bad input is a subclass of ``ValueError``
(as python-control's ``ControlDimension``), so ``except ValueError`` catches them.
"""


class BalancePinError(ValueError):
    """Base class of balance-pin's input errors."""


class ParameterError(BalancePinError):
    """A parameter is non-numeric, non-finite or outside its allowed range."""


class UnknownNameError(BalancePinError):
    """A name (model, actuation mode, controller, ...) is not one of the valid choices."""


class ShapeError(BalancePinError):
    """An array has the wrong shape (message says expected vs found)."""


class ControllabilityError(BalancePinError):
    """The linearized pair (A, B) is not controllable, so no stabilizing LQR exists."""


def check_choice(field, value, choices):
    """Return ``value`` if it is in ``choices``, else raise :class:`UnknownNameError`."""
    if value not in choices:
        raise UnknownNameError(
            f"{field} must be one of {', '.join(repr(c) for c in choices)}, got {value!r}"
        )
    return value


def check_range(field, value, low, high, unit=""):
    """Return ``value`` as float if it is a finite number in [low, high].

    Raises :class:`ParameterError` naming the field, the value and the range.
    """
    u = f" {unit}" if unit else ""
    if isinstance(value, bool):
        raise ParameterError(f"{field} must be a number in [{low}, {high}]{u}, got {value!r}")
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ParameterError(
            f"{field} must be a number in [{low}, {high}]{u}, got {value!r}"
        ) from None
    if not (x == x) or x in (float("inf"), float("-inf")):
        raise ParameterError(f"{field} must be finite, in [{low}, {high}]{u}, got {value!r}")
    if not (low <= x <= high):
        raise ParameterError(f"{field} must be in [{low}, {high}]{u}, got {x:g}")
    return x
