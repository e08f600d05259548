"""The pipeline's stages, each with its scalar and batched maths side by side (DESIGN.md, "Data flow").

One control step runs through them in this order::

    tau -> z_e = s(tau) -> V, grad V, u_ze -> d(x, z_e)      (safety)
        -> tau' (eq. 19)                                     (governor)
        -> nu(t, x), checked                                 (nominal)
        -> the QP filter (mininav.filter) or the explicit law
        -> for a period h: the held interval and the discrete governor (sampled)
        -> u, tau', StepInfo                                 (controller)

``path_nominal`` holds the shipped nominals (:class:`~mininav.PathNominal`,
:class:`~mininav.PurePursuit`, :class:`~mininav.VelocityPursuit`).
"""

from .controller import PathFollowingController
from .governor import Governor
from .path_nominal import PathNominal, PurePursuit, VelocityPursuit
from .sampled import SampledDesign

__all__ = [
    "Governor",
    "PathFollowingController",
    "PathNominal",
    "PurePursuit",
    "SampledDesign",
    "VelocityPursuit",
]
