"""Tire models: effects that add up to a tire, behind one vectorised interface.

>>> from vehsim.tires import make_tire
>>> Fx, Fy = make_tire("multi").forces(slip_ratio=[-0.1, 0.1], slip_angle=0.0, Fz=4000.0, vx=8.33)
"""

from .base import Effect, FunctionEffect, KernelEffect, TireModel, is_motion_resistance, replaced_effect
from .brush import BrushEffect, BrushParams, brush_forces, brush_law
from .effects import Bulldozing, Digging, SnowBraking
from .kinematics import ContactKinematics, theoretical_slip, wheel_kinematics
from .models import MODELS, SNOW_MODELS, make_tire
from .params import ASPHALT, DEFAULT_GEOMETRY, RUBBER_SNOW, SNOW_SNOW, TIRE_TYPES, TireGeometry

__all__ = [
    "Effect", "FunctionEffect", "KernelEffect", "TireModel", "is_motion_resistance", "replaced_effect", "BrushEffect", "BrushParams", "brush_forces", "brush_law",
    "Bulldozing", "Digging", "SnowBraking", "ContactKinematics", "theoretical_slip", "wheel_kinematics",
    "MODELS", "SNOW_MODELS", "make_tire", "ASPHALT", "DEFAULT_GEOMETRY", "RUBBER_SNOW", "SNOW_SNOW",
    "TIRE_TYPES", "TireGeometry",
]
