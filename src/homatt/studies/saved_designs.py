"""Saved designs: one reader of every file ``homatt design --save`` writes, and the controller
each file's guarantee is for.

Three kinds of file, told apart by their ``"kind"`` (and a slew plan by its ``"slew"`` section):

* ``"u_hom"`` / ``"u_fxt"``: a :class:`~homatt.design.vehicle_design.VehicleDesign` (Theorem 3 /
  Corollary 2 gains, the specs, the guarantee over the set, and the real loop's practical
  guarantee with its digital law when one was computed);
* the same with ``"slew"``: a :class:`~homatt.studies.slew_plan.PlannedSlew` (the eigenaxis profile,
  its start and target, and the tracking design);
* ``"u_hom_pi"``: a :class:`SavedIntegralDesign` (the homogeneous PID, its control period, the
  vehicle's inertia and limit when designed for one, and what its check measured).

:func:`load_design` returns that object; :func:`flown_controller` the controller the file's
guarantee speaks of at a control period (the practical guarantee's digital law when the period is
its own), and :func:`saved_tracker` an :class:`~homatt.loop.tracker.AttitudeTracker` flying it (a
plan with its profile as the reference).  Files written by homatt 0.3.0 (an integral file with
``"type"`` and no ``"kind"``) load with a FutureWarning.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..controllers.integral import HomogeneousIntegralController
from ..design.integral import INTEGRAL_KIND, IntegralDesign, integral_design_from_dict
from ..design.vehicle_design import VehicleDesign
from ..errors import FileFormatError
from ..files import atomic_write_text, read_json, strict_json
from ..loop.plant import validate_inertia
from ..loop.tracker import AttitudeTracker, validate_torque_limit
from ..loop.trajectories import ConstantAttitude
from .real_loop import digital_controller
from .slew_plan import PlannedSlew

__all__ = ["SavedIntegralDesign", "load_design", "design_from_file_data", "flown_controller", "saved_tracker",
           "saved_kind"]


@dataclass(frozen=True)
class SavedIntegralDesign:
    """A saved homogeneous PID (``homatt design --integral --save``): the ``design``
    (:class:`~homatt.design.integral.IntegralDesign`), the ``control_period`` (s) its zero-order
    hold was designed for, the vehicle's ``inertia`` (3x3, kg m^2) and ``torque_limit`` (3,) when
    the design was made for one (None otherwise), ``verified`` (what the check on simulated runs
    measured; None for a design from a PID) and ``certificate`` (the chain's interval check, as
    saved)."""

    design: IntegralDesign
    control_period: float
    inertia: np.ndarray | None = None
    torque_limit: np.ndarray | None = None
    verified: dict | None = None
    certificate: dict | None = field(default=None, repr=False)

    kind = INTEGRAL_KIND

    def controller(self) -> HomogeneousIntegralController:
        """The homogeneous PID at its own control period."""
        return HomogeneousIntegralController(self.design, self.control_period)

    def file_dict(self) -> dict:
        """The file's JSON-ready data (:func:`load_design` reads it back)."""
        return {"kind": INTEGRAL_KIND, "design": self.design.summary(), "control_period": self.control_period,
                "inertia": None if self.inertia is None else self.inertia.tolist(),
                "torque_limit": None if self.torque_limit is None else self.torque_limit.tolist(),
                "verified": self.verified, "certificate": self.certificate}

    def save(self, path) -> None:
        """Write the file (``homatt design --integral --save`` writes the same)."""
        atomic_write_text(path, strict_json(self.file_dict()) + "\n")

    @classmethod
    def from_dict(cls, data: dict, path="design file") -> "SavedIntegralDesign":
        """The saved integral design of ``data`` (``path`` names it in errors)."""
        try:
            design = integral_design_from_dict(data.get("design") or {})
            h = data.get("control_period")
            if isinstance(h, bool) or not isinstance(h, (int, float)) or not (math.isfinite(h) and h > 0):
                raise ValueError(f"control_period must be a positive number of seconds, got {h!r}")
            J = data.get("inertia")
            J = None if J is None else validate_inertia(J)
            if J is not None and J.shape != (3, 3):
                raise ValueError(f"inertia must be one 3x3 matrix, got shape {J.shape}")
            limit = data.get("torque_limit")
            limit = None if limit is None else validate_torque_limit(limit)
        except (TypeError, ValueError) as exc:
            raise FileFormatError(f"{path}: not a readable integral design ({exc})") from None
        return cls(design, float(h), J, limit, data.get("verified"), data.get("certificate"))


def saved_kind(data) -> str | None:
    """What a saved file's JSON holds: ``"u_hom"``, ``"u_fxt"``, ``"slew"`` (a planned slew),
    ``"u_hom_pi"``, or None when it is none of them."""
    if not isinstance(data, dict):
        return None
    kind = data.get("kind", data.get("type"))
    if kind == INTEGRAL_KIND:
        return INTEGRAL_KIND
    if kind in ("u_hom", "u_fxt"):
        return "slew" if "slew" in data else kind
    return None


def design_from_file_data(data, path="design file", certify: bool = False):
    """:func:`load_design` from the parsed JSON (``path`` names it in errors)."""
    if not isinstance(data, dict):
        raise FileFormatError(f"{path}: not a homatt design (a JSON object expected)")
    kind = saved_kind(data)
    if kind == INTEGRAL_KIND:
        if "kind" not in data:
            warnings.warn(f"{path}: an integral design written by homatt 0.3.0 ('type' without 'kind'); it loads "
                          f"today, save it again (homatt design --integral --save) before 0.4 drops 'type'",
                          FutureWarning, stacklevel=3)
        return SavedIntegralDesign.from_dict(data, path)
    if kind is None:
        raise FileFormatError(f"{path}: not a homatt design: its 'kind' must be 'u_hom', 'u_fxt' or '{INTEGRAL_KIND}' "
                              f"(homatt design --save writes one), got {data.get('kind', data.get('type'))!r}")
    vd = VehicleDesign.from_dict(data, path, certify)
    if kind == "slew":
        if not isinstance(data["slew"], dict):
            raise FileFormatError(f"{path}: its 'slew' section must be an object (homatt design --objective slew "
                                  f"--save writes one), got {type(data['slew']).__name__}")
        try:
            return PlannedSlew.from_file_dict(data, vd, str(path))
        except ValueError as exc:
            raise FileFormatError(str(exc)) from None
    return vd


def load_design(path, certify: bool = False):
    """What a saved design file holds (module doc): a
    :class:`~homatt.design.vehicle_design.VehicleDesign`, a
    :class:`~homatt.studies.slew_plan.PlannedSlew` or a :class:`SavedIntegralDesign`.

    A vehicle design's gains are rebuilt through Theorem 3's checks and its guarantee recomputed
    (the saved bounds must cover the recomputed ones); ``certify=True`` recomputes its certificate
    in interval arithmetic (python-flint).  An unreadable file is a
    :class:`~homatt.errors.FileFormatError` naming the path and what is wrong."""
    return design_from_file_data(read_json(path, "design file"), Path(path), certify)


def flown_controller(saved, control_period: float | None = None):
    """The controller ``saved``'s guarantee is for at ``control_period`` (s; None: the design's
    own): a vehicle design or plan whose practical guarantee was computed for this period flies its
    digital law (implicit, semi-implicit or explicit), otherwise u_hom / u_fxt; an integral design
    flies at its own period only (ValueError naming both periods otherwise)."""
    if isinstance(saved, SavedIntegralDesign):
        if control_period is not None and abs(control_period - saved.control_period) > 1e-9 * saved.control_period:
            raise ValueError(f"the integral design was made for a control period of {saved.control_period:g} s, "
                             f"not {control_period:g} s (its zero-order hold is part of the design)")
        return saved.controller()
    vd = saved.design if isinstance(saved, PlannedSlew) else saved
    if not isinstance(vd, VehicleDesign):
        raise TypeError(f"saved must be what load_design returns, got {type(saved).__name__}")
    g = vd.practical
    h = g.loop.control_period if (g is not None and control_period is None) else control_period
    if g is not None and h is not None and abs(g.loop.control_period - h) <= 1e-9 * h:
        return digital_controller(vd, g.loop)
    return vd.controller()


def saved_tracker(saved, reference=None, inertia=None, torque_limit=None, *,
                  quaternion_order: str | None = None) -> AttitudeTracker:
    """An :class:`~homatt.loop.tracker.AttitudeTracker` flying ``saved`` (what :func:`load_design`
    returns): its controller (:func:`flown_controller`), the design's inertia and torque limit
    (``inertia`` / ``torque_limit`` for an integral design made from a PID alone), and the reference
    (a plan's profile; otherwise ``reference``, default the identity held); ``quaternion_order``
    as for the tracker (the attitude given as a quaternion in that order)."""
    if not isinstance(saved, (VehicleDesign, PlannedSlew, SavedIntegralDesign)):
        raise TypeError(f"saved must be what load_design returns (load_design(path) first), got "
                        f"{type(saved).__name__}")
    if isinstance(saved, PlannedSlew):
        if reference is not None:
            raise ValueError("a planned slew flies its own profile: give no reference")
        reference = saved.reference
    if reference is None:
        reference = ConstantAttitude(np.eye(3))
    if isinstance(saved, SavedIntegralDesign):
        J = saved.inertia if inertia is None else inertia
        limit = saved.torque_limit if torque_limit is None else torque_limit
        if J is None:
            raise ValueError("this integral design was made from a PID alone: give the vehicle's inertia")
    else:
        specs = (saved.design if isinstance(saved, PlannedSlew) else saved).specs
        J = specs.inertia if inertia is None else inertia
        limit = specs.torque_limit if torque_limit is None else torque_limit
    return AttitudeTracker(flown_controller(saved), J, reference, limit, quaternion_order=quaternion_order)
