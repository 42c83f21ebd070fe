"""fishsim: a serial-chain robotic fish simulator built from RAPRPM variable-stiffness modules.

The library is organised one concern per module (see ``shared/DESIGN.md``):
``raprpm`` (one module's exact stiffness model), ``design`` (the paper's geometric design
problem), ``plots`` (figures), ``cli`` (the ``fishsim`` command).
"""

from fishsim.raprpm import ModuleGeometry, ModuleStack, paper_check_module

__all__ = ["ModuleGeometry", "ModuleStack", "paper_check_module", "__version__"]
__version__ = "0.1.0"
