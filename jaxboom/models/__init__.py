"""Aerodynamic models. Each is a pure right-hand side ``rhs(t, state, params) -> State``.

- ``averaged``: the corrected closed form (derived in ``tools/derive_averaged.py``), second
  order in beta, phi, omega1, omega2; ``averaged.loads(params, u, phi, omega1, omega2, Omega3)``;
  :class:`Averaged` for N wings.
- ``printed``: the paper's final equations as printed (for reproduction and comparison).
- ``strip``: the gamma-averaged strip theory by quadrature, exact alpha and |V_ef|, any
  coefficient law, N wings (:class:`Strip`).
- ``blade``: no averaging; the blade angle gamma is in the state (:class:`Blade`).
- ``bem``: :class:`BladeElement`, the general blade-element model of a
  :class:`jaxboom.Boomerang` (any planform, full rigid body in SI units, full-circle polars,
  induced velocity, tip loss); it flies with :func:`jaxboom.fly`, not ``simulate``.
- ``laws``: coefficient laws :class:`PaperLaw`, :class:`BoundedLaw`, :class:`TabulatedPolar`.

``jaxboom.simulate(model=...)`` takes a name below or any such callable, e.g.
``Strip(law=BoundedLaw(), n_wings=3)``.
"""

from __future__ import annotations

from collections.abc import Callable

from . import averaged, bem, blade, laws, printed, strip
from ._base import LoadsModel
from .averaged import Averaged
from .bem import BladeElement
from .blade import Blade
from .laws import BoundedLaw, CoefficientLaw, PaperLaw, TabulatedPolar
from .printed import Printed
from .strip import Strip

__all__ = [
    "averaged",
    "printed",
    "strip",
    "blade",
    "bem",
    "BladeElement",
    "laws",
    "LoadsModel",
    "Averaged",
    "Strip",
    "Blade",
    "Printed",
    "CoefficientLaw",
    "PaperLaw",
    "BoundedLaw",
    "TabulatedPolar",
    "MODELS",
    "get_rhs",
    "resolve",
]

MODELS: dict[str, Callable] = {
    "averaged": averaged.rhs,
    "printed": printed.rhs,
    "strip": strip.rhs,
    "blade": blade.rhs,
}


_OBJECTS = {"averaged": Averaged, "printed": Printed, "strip": Strip, "blade": Blade}


def resolve(model: str | Callable) -> Callable:
    """The model object for a name (``"averaged"`` -> ``Averaged()``, ...) or the callable itself.

    Both integrators take the result: a :class:`LoadsModel` goes through the rigid-body core,
    any other callable ``rhs(t, state, params)`` is used as it is.
    """
    if callable(model):
        return model
    try:
        return _OBJECTS[model]()
    except (KeyError, TypeError):
        raise ValueError(f"unknown model {model!r}; choose one of {sorted(MODELS)} or pass a callable rhs") from None


def get_rhs(model: str | Callable) -> Callable:
    """The right-hand side for a model name (or a user-supplied ``rhs(t, state, params)``)."""
    if callable(model):
        return model
    try:
        return MODELS[model]
    except (KeyError, TypeError):  # TypeError: an unhashable model, e.g. a list
        raise ValueError(f"unknown model {model!r}; choose one of {sorted(MODELS)} or pass a callable rhs") from None


def needs_gamma(model: str | Callable) -> bool:
    """Whether the model integrates the blade angle (``State.gamma``)."""
    if model == "blade" or model is blade.rhs:
        return True
    return bool(getattr(model, "needs_gamma", False))
