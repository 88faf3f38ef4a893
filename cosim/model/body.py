"""Segment model of the sagittal biped from body height and mass (the paper's Table I).

Seven rigid segments: trunk (HAT: head, arms and trunk), and for each leg a thigh, a shank
and a foot.  Masses, centre-of-mass (CoM) locations and radii of gyration come from Winter's
anthropometric table (``cosim/data/segment_parameters_winter.csv``); segment lengths from
Winter's body-height fractions (see ``cosim/data/CITATION.md``).

Errata of the paper's Table I, decided here:

* ``Lan = .39H`` cannot be: the whole leg (hip to ankle) is 0.491H.  Winter's ankle height is
  0.039H, which is what this model uses (``ANKLE_HEIGHT_FRACTION``).
* The trunk radius of gyration ``1.142 Ltr`` is not about the trunk's CoM.  Winter's radius of
  gyration of the HAT about its CoM is 0.496 of its length, and by the parallel-axis theorem
  with the CoM 0.626 Ltr above the hip, 1.142 Ltr is not about the hip or the shoulder either
  (those are 0.798 and 0.621 Ltr): it belongs to Winter's other HAT definition (greater
  trochanter to mid-rib), whose length and CoM differ.  Used about the CoM it would overstate
  the trunk's inertia by (1.142/0.496)^2 = 5.3 times.  This model uses 0.496 Ltr about the CoM.

Geometry of the foot: the sole is ``Lan`` below the ankle; the heel is ``Lab`` behind and the
toe ``Laf`` ahead of the ankle.  The split of Winter's foot length 0.152H at the ankle,
``Lab = 0.26 Lf``, is measured on Winter's Table A.1 markers (heel, lateral malleolus and toe in
mid-stance; a test re-measures it).
"""

from __future__ import annotations

from dataclasses import dataclass
from importlib import resources

import numpy as np
import pandas as pd

# Winter, Fig. 4.1: heights of joint centres as fractions of body height H.
HIP_HEIGHT_FRACTION = 0.530
KNEE_HEIGHT_FRACTION = 0.285
ANKLE_HEIGHT_FRACTION = 0.039  # the paper's "Lan = .39H" is a typo for this
SHOULDER_HEIGHT_FRACTION = 0.818
FOOT_LENGTH_FRACTION = 0.152
# Measured on Winter's Table A.1 markers: horizontal heel-to-ankle distance over heel-to-toe.
HEEL_TO_ANKLE_OF_FOOT_LENGTH = 0.26

SEGMENT_NAMES = ("trunk", "thigh_r", "shank_r", "foot_r", "thigh_l", "shank_l", "foot_l")
LEGS = ("r", "l")
# the six actuated joints, in the order of every joint array of the project
JOINTS = ("hip_r", "knee_r", "ankle_r", "hip_l", "knee_l", "ankle_l")


@dataclass(frozen=True)
class Segment:
    """One rigid segment.  Lengths in m, mass in kg, inertia in kg m^2 about the CoM."""

    name: str
    mass: float
    length: float
    com_from_proximal: float  # fraction of length from the proximal joint to the CoM
    radius_of_gyration: float  # about the CoM, m
    winter_segment: str

    @property
    def inertia(self) -> float:
        return self.mass * self.radius_of_gyration**2


@dataclass(frozen=True)
class BodyModel:
    """The biped's segments and foot geometry (Table I) for height H and mass M."""

    height: float
    mass: float
    segments: dict[str, Segment]
    thigh_length: float
    shank_length: float
    trunk_length: float
    foot_length: float
    ankle_height: float  # Lan: sole to ankle
    heel_to_ankle: float  # Lab
    ankle_to_toe: float  # Laf

    @property
    def leg_length(self) -> float:
        """Hip to ankle (thigh + shank), m."""
        return self.thigh_length + self.shank_length

    @property
    def standing_hip_height(self) -> float:
        return self.leg_length + self.ankle_height

    def masses(self) -> np.ndarray:
        return np.array([self.segments[n].mass for n in SEGMENT_NAMES])

    def inertias(self) -> np.ndarray:
        return np.array([self.segments[n].inertia for n in SEGMENT_NAMES])

    def table(self) -> pd.DataFrame:
        """One row per segment, for ``segments.csv``."""
        rows = []
        for name in SEGMENT_NAMES:
            s = self.segments[name]
            rows.append(
                {
                    "segment": name,
                    "mass_kg": s.mass,
                    "length_m": s.length,
                    "inertia_kgm2": s.inertia,
                    "com_from_proximal_m": s.com_from_proximal * s.length,
                    "com_fraction_from_proximal": s.com_from_proximal,
                    "radius_of_gyration_m": s.radius_of_gyration,
                    "winter_segment": s.winter_segment,
                }
            )
        return pd.DataFrame(rows)


def winter_segment_table() -> pd.DataFrame:
    """Winter's segment parameters as shipped in the package, indexed by segment name."""
    with resources.files("cosim.data").joinpath("segment_parameters_winter.csv").open() as f:
        return pd.read_csv(f).set_index("segment")


def body_model(height: float, mass: float) -> BodyModel:
    """Table I: segment lengths, masses, CoM locations and inertias from H (m) and M (kg)."""
    if not (height > 0 and mass > 0):
        raise ValueError(f"body height and mass must be positive, got H={height}, M={mass}")
    winter = winter_segment_table()
    thigh = (HIP_HEIGHT_FRACTION - KNEE_HEIGHT_FRACTION) * height
    shank = (KNEE_HEIGHT_FRACTION - ANKLE_HEIGHT_FRACTION) * height
    trunk = (SHOULDER_HEIGHT_FRACTION - HIP_HEIGHT_FRACTION) * height
    foot = FOOT_LENGTH_FRACTION * height

    def segment(name: str, winter_name: str, length: float) -> Segment:
        row = winter.loc[winter_name]
        return Segment(
            name=name,
            mass=float(row.mass_fraction) * mass,
            length=length,
            com_from_proximal=float(row.com_from_proximal),
            radius_of_gyration=float(row.rg_about_com) * length,
            winter_segment=winter_name,
        )

    segments = {"trunk": segment("trunk", "hat", trunk)}
    for leg in LEGS:
        segments[f"thigh_{leg}"] = segment(f"thigh_{leg}", "thigh", thigh)
        segments[f"shank_{leg}"] = segment(f"shank_{leg}", "leg", shank)
        segments[f"foot_{leg}"] = segment(f"foot_{leg}", "foot", foot)
    lab = HEEL_TO_ANKLE_OF_FOOT_LENGTH * foot
    return BodyModel(
        height=height,
        mass=mass,
        segments=segments,
        thigh_length=thigh,
        shank_length=shank,
        trunk_length=trunk,
        foot_length=foot,
        ankle_height=ANKLE_HEIGHT_FRACTION * height,
        heel_to_ankle=lab,
        ankle_to_toe=foot - lab,
    )
