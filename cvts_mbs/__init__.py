"""cvts-mbs: high-frequency vertical vehicle-track coupled dynamics.

`Simulation` runs a scenario through the pipeline (`cvts_mbs.simulation`); `load_spec` reads and validates its
model files into one `ModelSpec` (`cvts_mbs.spec`). Element laws shared by the frequency-domain and the Exudyn
time-domain solvers live in `cvts_mbs.elements`; reduced FE bases of rails and wheelsets in `cvts_mbs.modal`.
"""

from .errors import InputError, SolverError

__version__ = "0.1.0"

__all__ = ["InputError", "ModelSpec", "Simulation", "SolverError", "__version__", "load_spec"]

#: Names imported on first use (the solvers' compiled kernels and Exudyn load only when needed).
_LAZY = {"Simulation": "simulation", "ModelSpec": "spec", "load_spec": "spec"}


def __getattr__(name):
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(f".{_LAZY[name]}", __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
