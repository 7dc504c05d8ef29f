"""ftsmc: from the paper's controller to verified C, for the paper's arm, the shipped robots and yours.

The journey in Python (the same as the commands)::

    import ftsmc
    arm = ftsmc.new("my_arm", urdf="my_arm.urdf")       # model, scenario (SPEC §11), tuned gains
    arm = ftsmc.load("my_arm")                          # or "ur5", "panda", or None: the paper's arm
    traj, metrics = arm.simulate(case=1)
    table = arm.compare()
    arm.tune("proposed", trials=24)
    arm.export("fw", controller="proposed", bake=True)

Imports are lazy: ``import ftsmc`` loads neither SymPy nor CasADi.
"""
from __future__ import annotations

from .api import Arm, load, new

__all__ = ["Arm", "load", "new"]
