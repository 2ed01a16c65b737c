"""brdfx artifacts as a Mitsuba 3 BSDF: ``brdfx.mitsuba.register()`` then
``mi.load_dict({"type": "brdfx", "filename": "gold.brdfx"})``.

The plugin (:mod:`brdfx.mitsuba.bsdf`) opens the artifact through every check of ``brdfx validate`` and
evaluates it natively in Dr.Jit (ABC kinds, :mod:`brdfx.mitsuba.abc`) or through onnxruntime on the
wavefront (``"backend": "onnx"``, any direction-signature artifact). :mod:`brdfx.mitsuba.scene` builds the
preview scenes of ``brdfx render``, :mod:`brdfx.mitsuba.compare` the paper's side-by-side figures.

Mitsuba's LLVM variants need a newer libLLVM than Debian 12's 14/15 (they abort with "Cannot select:
fminimum"): importing this package points ``DRJIT_LIBLLVM_PATH`` at the newest ``libLLVM-16`` or later it
finds (:func:`find_libllvm`), before any submodule imports Dr.Jit, unless the user has set the variable.
"""

from __future__ import annotations

import glob
import os
import re

from brdfx.errors import InputError

LLVM_SEARCH = ("/usr/lib/x86_64-linux-gnu/libLLVM-*.so*", "/usr/lib/aarch64-linux-gnu/libLLVM-*.so*",
               "/usr/lib/llvm-*/lib/libLLVM*.so*", "/usr/lib64/libLLVM*.so*")
MIN_LLVM = 16
DEFAULT_VARIANT = "llvm_ad_rgb"
_registered: set[str] = set()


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


def import_mitsuba():
    """``mitsuba`` (with ``DRJIT_LIBLLVM_PATH`` set above); a one-line error if it is not installed."""
    try:
        import mitsuba
    except ImportError:
        raise InputError("Mitsuba 3 is not installed (pip install 'brdfx[render]'), or use --renderer quick") from None
    return mitsuba


def set_variant(variant: str | None = None):
    """Set ``variant`` (default: keep the current one, else :data:`DEFAULT_VARIANT`) and register the plugin."""
    mi = import_mitsuba()
    wanted = variant or mi.variant() or DEFAULT_VARIANT
    if wanted not in mi.variants():
        raise InputError(f"Mitsuba variant {wanted!r} is not available (choose from {', '.join(mi.variants())})")
    if mi.variant() != wanted:
        mi.set_variant(wanted)
    register()
    return mi


def register() -> None:
    """Register the ``brdfx`` BSDF for Mitsuba's current variant (setting :data:`DEFAULT_VARIANT` if none)."""
    mi = import_mitsuba()
    if mi.variant() is None:
        mi.set_variant(DEFAULT_VARIANT)
    if mi.variant() in _registered:
        return
    from brdfx.mitsuba.bsdf import make_plugin

    mi.register_bsdf("brdfx", make_plugin())
    _registered.add(mi.variant())
