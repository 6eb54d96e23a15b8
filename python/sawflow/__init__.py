"""sawflow: 2-D granular layers on a vertically vibrated sawtooth base.

Simulates the stratified horizontal flow of Levanon & Rapaport, PRE 64, 011304 (2001)::

    import sawflow
    scene = sawflow.Scene().replace(**{"grains.layers": 8, "base.teeth": 20})
    result = sawflow.run(scene, output="run.h5")
    print(result.flow, "+-", result.flow_err)
    result.profile.z, result.profile.velocity, result.profile.error
"""

try:
    from importlib.metadata import PackageNotFoundError, version as _dist_version

    __version__ = _dist_version("sawflow")
except PackageNotFoundError:  # pragma: no cover - running from a source tree
    __version__ = "0.1.0"

from sawflow.engine import HardEngine, SoftEngine
from sawflow.io import load
from sawflow.result import Result
from sawflow.run import run
from sawflow.scene import Scene
from sawflow.sweeps import Sweep, load_sweep, sweep

__all__ = ["Scene", "run", "load", "Result", "SoftEngine", "HardEngine", "Sweep", "sweep",
           "load_sweep", "__version__"]
