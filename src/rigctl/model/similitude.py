"""Jaschinski similitude at the rig's 1:5 scale: full-scale quantities to rig quantities and back.

Jaschinski's "same material, same gravity" similarity (the rig's choice, paper ref. [2]) with length factor
φ = 1/5: mass φ³ (1/125), speed √φ, time √φ, acceleration 1, force φ³, torque φ⁴, inertia φ⁵,
stress/pressure φ (not used for the pneumatic brake, which is sized for the rig directly).
The factors below multiply a full-scale value to give the rig value.
"""

from __future__ import annotations

import math

SCALE: float = 5.0
"""Full-scale length over rig length."""

LENGTH_FACTOR: float = 1.0 / SCALE
MASS_FACTOR: float = LENGTH_FACTOR**3
SPEED_FACTOR: float = math.sqrt(LENGTH_FACTOR)
TIME_FACTOR: float = math.sqrt(LENGTH_FACTOR)
ACCELERATION_FACTOR: float = 1.0
FORCE_FACTOR: float = MASS_FACTOR
TORQUE_FACTOR: float = FORCE_FACTOR * LENGTH_FACTOR
INERTIA_FACTOR: float = MASS_FACTOR * LENGTH_FACTOR**2

KMH_PER_MPS: float = 3.6


def kmh_to_rig_mps(v_kmh: float) -> float:
    """Full-scale speed in km/h to rig surface speed in m/s (100 km/h → 12.42 m/s)."""
    return v_kmh / KMH_PER_MPS * SPEED_FACTOR


def rig_mps_to_kmh(v_mps: float) -> float:
    """Rig surface speed in m/s to full-scale km/h."""
    return v_mps / SPEED_FACTOR * KMH_PER_MPS


def axle_load_t_to_rig_kg(t: float) -> float:
    """Full-scale axle load in tonnes to rig axle load in kg (12 t → 96 kg)."""
    return t * 1000.0 * MASS_FACTOR


def rig_kg_to_axle_load_t(kg: float) -> float:
    """Rig axle load in kg to full-scale tonnes per axle."""
    return kg / MASS_FACTOR / 1000.0
