"""Typed errors a user can cause.

The CLI turns any :class:`RatescaleError` into one line on stderr and exit status 2.
"""


class RatescaleError(ValueError):
    """Base class of errors caused by user input (bad value, bad file, bad key)."""


class InputError(RatescaleError):
    """A value given by the user is outside what is allowed; the message names both."""


class ModelFileError(RatescaleError):
    """A calibrated-model, material, campaign or store file is malformed."""


class ConvergenceError(RuntimeError):
    """The nonlinear time step did not converge even after the allowed step cuts."""
