"""Import Open3D on a fresh machine.

open3d 0.20 links against ``libusb-1.0.so.0``, which a fresh Debian machine lacks. The PyPI package
``libusb-package`` (a dependency of lpmtool) ships that library; loading it with RTLD_GLOBAL before the first
``import open3d`` satisfies the dynamic linker, so the README's pip install is all a machine needs.
"""

from __future__ import annotations

import ctypes
import os
from functools import lru_cache
from types import ModuleType


@lru_cache(maxsize=1)
def open3d() -> ModuleType:
    """The `open3d` module, with libusb preloaded when the system lacks it."""
    try:
        ctypes.CDLL("libusb-1.0.so.0", mode=ctypes.RTLD_GLOBAL)
    except OSError:
        import libusb_package

        path = libusb_package.get_library_path()
        if path is not None:
            ctypes.CDLL(os.fspath(path), mode=ctypes.RTLD_GLOBAL)
    import open3d as o3d

    o3d.utility.set_verbosity_level(o3d.utility.VerbosityLevel.Error)
    return o3d
