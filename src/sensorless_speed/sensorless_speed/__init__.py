"""Sensorless PMSM speed estimation, the ROS-free core.

Modules (one concept each):

- :mod:`.params`      motor, drive and estimator parameters (frozen dataclasses, SI units)
- :mod:`.model`       PMSM equations (4)-(6) and their energy balance
- :mod:`.drive`       open-loop voltage drive (37)-(40)
- :mod:`.scenarios`   the paper's experiments and constant operating points
- :mod:`.noise`       current noise through the shaping filter W(s)
- :mod:`.simulate`    RK4 integration to uniformly sampled records
- :mod:`.recurrence`  vectorised first-order linear recurrences
- :mod:`.regression`  psi, phi of (33) and the frequency regression
- :mod:`.estimators`  the methods behind one streaming/array protocol
- :mod:`.kernels`     the estimators' per-sample step compiled with numba (optional)
- :mod:`.stamps`      outlier stamps, gaps and new time bases
- :mod:`.session`     what the live node does around an estimator, without ROS
- :mod:`.metrics`     final error, RMS error, settling time, excitation (whole or chunked)
- :mod:`.columns`     per-sample columns in memory or spilled to a temporary file
- :mod:`.validation`  offline validation of a recording in chunks
- :mod:`.config`      ROS 2 style parameter files, shared by nodes and CLIs
"""

__version__ = "0.1.0"
