"""uavtl: connectivity-aware UAV path design with deep RL and transfer learning.

The package is layered along the pipeline: ``config`` (scenarios) -> ``city`` (buildings, sites)
-> ``radio`` (path loss, antennas, LoS) -> ``maps`` (Monte Carlo outage maps, HDF5 cache) ->
``cli``. Heavy modules (Numba kernels, h5py, matplotlib) are imported lazily so that
``import uavtl_cli`` and ``uavtl --help`` stay fast.
"""

from __future__ import annotations

__version__ = "0.1.0"

__all__ = ["__version__"]
