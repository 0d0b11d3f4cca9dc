"""NDI Studio: from a 3-D scan of a composite part to a verified ABB RAPID program
for ultrasonic inspection (edge-fit coverage planning, coverage judge, ABB
post-processor for the registry's robots: the IRB-120, the IRB 1200).
"""

__version__ = "0.1.0"

from ndi_studio.open3d_import import defer_open3d_addons as _defer_open3d_addons

_defer_open3d_addons()
