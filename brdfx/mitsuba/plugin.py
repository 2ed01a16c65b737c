"""Mitsuba variants and the registration of the ``brdfx`` BSDF (:mod:`brdfx.mitsuba.bsdf`), per variant."""

from __future__ import annotations

import mitsuba as mi

from brdfx.errors import InputError
from brdfx.mitsuba.bsdf import make_plugin

DEFAULT_VARIANT = "llvm_ad_rgb"
_registered: set[str] = set()


def set_variant(variant: str | None = None):
    """Set ``variant`` (default: keep the current one, else :data:`DEFAULT_VARIANT`), register the plugin for
    it and return ``mitsuba``."""
    wanted = variant or mi.variant() or DEFAULT_VARIANT
    if wanted not in mi.variants():
        raise InputError(f"Mitsuba variant {wanted!r} is not available (choose from {', '.join(mi.variants())})")
    if mi.variant() != wanted:
        mi.set_variant(wanted)
    register()
    return mi


def register() -> None:
    """Register the ``brdfx`` BSDF for Mitsuba's current variant (setting :data:`DEFAULT_VARIANT` if none)."""
    if mi.variant() is None:
        mi.set_variant(DEFAULT_VARIANT)
    if mi.variant() not in _registered:
        mi.register_bsdf("brdfx", make_plugin())
        _registered.add(mi.variant())
