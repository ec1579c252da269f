"""Physical properties of every object material, in one table a user can extend.

A row gives the nominal mass (Table 1 of the paper) with its per-object spread, the colours an
object of that material may have (the paper's original code), the contact model (MuJoCo `solref`/`solimp`) for
hard and, where the material can be soft, soft instances, the friction coefficient and the
thermal effusivity that makes a material feel cold. Adding a material is adding one row to
`MATERIALS` (and its words to `pipeline.perception.vocabulary.DESCRIPTIONS`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pipeline.types import GroundTruth

# RGBA of every colour name an object can have; the vision module names colours by hue.
COLOUR_RGBA: dict[str, tuple[float, float, float, float]] = {
    "red": (0.85, 0.08, 0.08, 1.0),
    "orange": (0.95, 0.45, 0.05, 1.0),
    "yellow": (0.92, 0.85, 0.08, 1.0),
    "green": (0.1, 0.7, 0.15, 1.0),
    "blue": (0.08, 0.22, 0.9, 1.0),
    "purple": (0.55, 0.12, 0.8, 1.0),
}
ANY_COLOUR: tuple[str, ...] = ("red", "green", "blue", "yellow", "purple", "orange")


@dataclass(frozen=True)
class Contact:
    """A MuJoCo contact model: `solref` (time constant s, damping ratio) and `solimp` (dmin, dmax, width)."""

    timeconst: float
    dampratio: float
    dmin: float
    dmax: float
    width: float

    @property
    def solref(self) -> str:
        return f"{self.timeconst:g} {self.dampratio:g}"

    @property
    def solimp(self) -> str:
        return f"{self.dmin:g} {self.dmax:g} {self.width:g}"

    def static_stiffness(self, mass_kg: float) -> float:
        """Quasi-static force per penetration (N/m) of this contact holding a body of `mass_kg`.

        MuJoCo's soft contact pushes with k·r·d/(1-d) times the effective mass, where
        k = 1/(dmax²·timeconst²·dampratio²) is the reference stiffness (per unit mass).
        """
        k = 1.0 / (self.dmax**2 * self.timeconst**2 * self.dampratio**2)
        return mass_kg * k * self.dmax / (1.0 - self.dmax)


HARD = Contact(timeconst=0.004, dampratio=1.0, dmin=0.95, dmax=0.99, width=0.001)
SOFT = Contact(timeconst=0.03, dampratio=1.0, dmin=0.6, dmax=0.9, width=0.005)


@dataclass(frozen=True)
class Material:
    """One row of the material table."""

    name: str
    mass_g: float  # nominal mass of a 4 cm object (Table 1)
    mass_spread: float  # per-object mass varies uniformly within ±spread (fraction of mass_g)
    colours: tuple[str, ...]
    soft_probability: float  # chance that an instance is soft (0: always hard, 1: always soft)
    friction: float  # sliding friction coefficient
    effusivity: float  # thermal effusivity, W·s^0.5/(m²·K): high feels cold
    hard: Contact = HARD
    soft: Contact = SOFT


MATERIALS: dict[str, Material] = {
    m.name: m
    for m in (
        Material("metal", 300.0, 0.15, ("yellow", "orange"), 0.0, 0.35, 12000.0),
        Material("glass", 150.0, 0.15, ("red", "blue", "yellow", "green"), 0.0, 0.3, 1500.0),
        Material("ceramic", 100.0, 0.12, ANY_COLOUR, 0.0, 0.6, 900.0),
        Material("plastic", 30.0, 0.15, ANY_COLOUR, 0.5, 0.55, 550.0),
        Material("fibre", 10.0, 0.2, ANY_COLOUR, 1.0, 0.9, 150.0),
    )
}


def material(name: str) -> Material:
    """The table row of `name`; an unknown material is an error listing the known ones."""
    try:
        return MATERIALS[name]
    except KeyError:
        raise KeyError(f"unknown material {name!r}; known: {', '.join(MATERIALS)}") from None


def sample_truth(name: str, rng: np.random.Generator) -> GroundTruth:
    """Draw one object's hidden properties of material `name` (mass within the spread, soft or hard)."""
    row = material(name)
    mass_kg = row.mass_g * (1.0 + row.mass_spread * rng.uniform(-1.0, 1.0)) / 1000.0
    soft = bool(rng.random() < row.soft_probability)
    contact = row.soft if soft else row.hard
    return GroundTruth(
        material=row.name,
        mass_kg=float(mass_kg),
        soft=soft,
        stiffness=float(contact.static_stiffness(mass_kg)),
        friction=row.friction,
        thermal_effusivity=row.effusivity,
    )


def contact_of(truth: GroundTruth) -> Contact:
    """The contact model an object with this ground truth is simulated with."""
    row = material(truth.material)
    return row.soft if truth.soft else row.hard
