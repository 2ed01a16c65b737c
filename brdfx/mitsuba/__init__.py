"""brdfx artifacts as a Mitsuba 3 BSDF: ``brdfx.mitsuba.register()`` then
``mi.load_dict({"type": "brdfx", "filename": "gold.brdfx"})``.

The plugin (:mod:`brdfx.mitsuba.bsdf`) opens the artifact through every check of ``brdfx validate`` and
evaluates it natively in Dr.Jit (ABC kinds, :mod:`brdfx.mitsuba.abc`; RGB hybrids, with
:mod:`brdfx.mitsuba.hybrid`) or through onnxruntime on the wavefront (``"backend": "onnx"``, any
direction-signature artifact). :mod:`brdfx.mitsuba.plugin` sets variants and registers it,
:mod:`brdfx.mitsuba.scene` builds the scenes of ``brdfx render``, :mod:`brdfx.mitsuba.compare` the paper's
side-by-side figures.

Mitsuba's LLVM variants need a newer libLLVM than Debian 12's 14/15 (they abort with "Cannot select:
fminimum"): importing this package points ``DRJIT_LIBLLVM_PATH`` at the newest ``libLLVM-16`` or later it
finds (:func:`find_libllvm`), before Mitsuba is imported, unless the user has set the variable.
"""

from __future__ import annotations

import glob
import os
import re

LLVM_SEARCH = ("/usr/lib/x86_64-linux-gnu/libLLVM-*.so*", "/usr/lib/aarch64-linux-gnu/libLLVM-*.so*",
               "/usr/lib/llvm-*/lib/libLLVM*.so*", "/usr/lib64/libLLVM*.so*")
MIN_LLVM = 16


def find_libllvm() -> str | None:
    """The newest libLLVM (major >= 16) on the usual library paths, or None."""
    best: tuple[int, str] | None = None
    for pattern in LLVM_SEARCH:
        for path in glob.glob(pattern):
            m = re.search(r"(?:LLVM-|llvm-)(\d+)", path)
            if m and int(m.group(1)) >= MIN_LLVM and (best is None or int(m.group(1)) > best[0]):
                best = (int(m.group(1)), path)
    return best[1] if best else None


if "DRJIT_LIBLLVM_PATH" not in os.environ and find_libllvm():
    os.environ["DRJIT_LIBLLVM_PATH"] = find_libllvm()

from brdfx.mitsuba.bsdf import wavefront  # noqa: E402  (after the LLVM path)
from brdfx.mitsuba.plugin import DEFAULT_VARIANT, register, set_variant  # noqa: E402

__all__ = ["DEFAULT_VARIANT", "find_libllvm", "register", "set_variant", "wavefront"]
