"""fishsim: a serial-chain robotic fish simulator built from RAPRPM variable-stiffness modules.

The library is organised one concern per module (see ``shared/DESIGN.md``):
``raprpm`` (one module's exact stiffness model), ``body`` (fish spec and Pinocchio model),
``drive`` (head drive), ``sim`` (the simulator), ``design`` (the paper's geometric design
problem), ``plots`` (figures), ``cli`` (the ``fishsim`` command).
"""

from fishsim.body import FishSpec, build_model, default_fish
from fishsim.drive import AngleDrive, FrequencyProfile, PDServo, TorqueDrive
from fishsim.raprpm import ModuleGeometry, ModuleStack, paper_check_module
from fishsim.sim import FishDynamics, SimulationError, Simulator, Trajectory, load_trajectory

__all__ = [
    "ModuleGeometry", "ModuleStack", "paper_check_module", "__version__",
    "FishSpec", "build_model", "default_fish",
    "AngleDrive", "FrequencyProfile", "PDServo", "TorqueDrive",
    "FishDynamics", "SimulationError", "Simulator", "Trajectory", "load_trajectory",
]
__version__ = "0.1.0"
