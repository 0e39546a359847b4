"""Classical on-line coverage planners, on SweepField-v0's three actions and three readings plus the robot's pose.

* :class:`BAStar`: on-line boustrophedon with backtracking (Viet et al., "BA*", Applied Intelligence 2013);
* :class:`SpiralSTC`: on-line Spiral-STC (Gabriely and Rimon 2002).

Both need :class:`PoseObservation` around the env (the pose from ``info``); their map is built from the
readings and their own path only (:mod:`baselines.planners.robot`).
"""

from baselines.planners.ba_star import BAStar
from baselines.planners.pose import PoseObservation
from baselines.planners.robot import Planner
from baselines.planners.spiral_stc import SpiralSTC

__all__ = ["BAStar", "Planner", "PoseObservation", "SpiralSTC"]
