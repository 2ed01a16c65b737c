"""The ``brdfx`` Mitsuba 3 BSDF: an artifact evaluated natively in Dr.Jit or through onnxruntime.

    {"type": "brdfx", "filename": "gold.brdfx", "backend": "native" | "onnx"}
    {"type": "brdfx", "merl": "nylon"}      the Neural-BRDF reference of a built-in MERL material (RGB variants)

The artifact is opened through every check of ``brdfx validate``
(:func:`brdfx.artifact.validate.validated_artifact`). Only the direction signature can be rendered; an in-plane
model gets one error saying how to make a direction model from it.

* ``native`` (default for ``abc``, ``spectral-abc`` and ``rgb-hybrid``), in Dr.Jit, so it runs vectorised in
  every variant, with ``kd``, ``A``, ``B``, ``C``, ``eta`` exposed to ``mi.traverse``:

  - ``abc``, ``spectral-abc``: Eq. 3, f = kd/pi + A lobe (:mod:`brdfx.mitsuba.abc`);
  - ``rgb-hybrid``: that ABC times exp(g_k) per channel k (:mod:`brdfx.mitsuba.hybrid`; g's coefficients are
    constants of the kernel, not traversed).

  Every kind samples the ABC lobe (:class:`brdfx.mitsuba.abc.LobeSampler`) mixed with cosine-weighted
  directions; a hybrid's sample weight is its own f cos / pdf (g is bounded, so the weight stays bounded).
* ``onnx``: the artifact's graph through onnxruntime, one batch per wavefront (any direction-signature
  artifact, e.g. the spectral ``hybrid``; an artifact with ABC parameters samples its ABC lobe). It needs a
  JIT variant with symbolic loops, calls and conditionals off (wavefront mode, :func:`wavefront`; arrays
  become numpy at every call).

Colour. In RGB variants an RGB artifact is used as it is and a spectral one by its Eq. 2 linear sRGB
(CIE A, :func:`brdfx.cache.srgb_matrix`; f is linear in kd and A, so converting kd and A converts
f). In spectral variants a spectral artifact's kd(λ), A(λ) are interpolated linearly at the sampled
wavelengths (clamped to its range, as its graph does), and an RGB artifact is upsampled with Mitsuba's
sRGB model (``srgb_model_fetch``/``srgb_model_eval``, Jakob & Hanika 2019). That model maps [0, 1]
colours; kd/pi and A are not bounded by 1, so each colour is scaled as Mitsuba scales unbounded
(emitter) colours: spectrum = 2 max(rgb) * model(rgb / (2 max(rgb))).

An RGB hybrid's exp(g_k) differs per channel and per direction, so no constant kd(λ), A(λ) carries it (a
product of upsampled spectra does not project to the product of the colours). Its spectral variants
upsample the per-channel product f_k = (kd_k/pi + A_k lobe) exp(g_k) per lane instead, by the same scaled
model: :func:`upsampled` interpolates the model's coefficients per lane (:func:`srgb_model_table`) exactly as
``srgb_model_fetch`` does for one colour, so each sample's spectrum is Mitsuba's own upsampling of its f.
A grey f stays a flat spectrum of the same value.
"""

from __future__ import annotations

import functools
import math
from pathlib import Path

import drjit as dr
import mitsuba as mi
import numpy as np

from brdfx.artifact.document import Artifact
from brdfx.artifact.format import FLOAT64_KINDS
from brdfx.artifact.runtime import Model
from brdfx.artifact.validate import artifact_root, validated_artifact
from brdfx.errors import BrdfxError, InputError
from brdfx.materials.loew2012 import loew2012_parameters
import brdfx.mitsuba.nbrdf as nbrdf
from brdfx.mitsuba.abc import LobeSampler, lobe
from brdfx.mitsuba.hybrid import Correction
from brdfx.model.hybrid import HybridParameters
from brdfx.cache import srgb_matrix

BACKENDS = ("native", "onnx")
NATIVE_KINDS = ("abc", "spectral-abc", "rgb-hybrid")


def open_artifact(filename: str | Path, backend: str | None = None) -> tuple[Artifact, str]:
    """(artifact, backend): the artifact after ``brdfx validate``'s checks, and the backend that will evaluate it."""
    path = artifact_root(filename)
    try:
        artifact = validated_artifact(path)
    except BrdfxError as exc:
        raise InputError(str(exc)) from None
    if artifact.signature != "direction":
        raise InputError(
            f"{path}: a {artifact.kind} artifact with the {artifact.signature} signature takes in-plane angles "
            f"only, which a renderer cannot evaluate; make a direction model from it: 'brdfx measure {path} "
            f"-o m.meas' then 'brdfx fit m.meas --spectral -o fit' (a spectral ABC artifact)")
    backend = backend or ("native" if artifact.kind in NATIVE_KINDS else "onnx")
    if backend not in BACKENDS:
        raise InputError(f"backend {backend!r}: choose {' or '.join(BACKENDS)}")
    if backend == "native" and artifact.kind not in NATIVE_KINDS:
        raise InputError(f"{path}: the native backend evaluates {', '.join(NATIVE_KINDS)} artifacts; use backend "
                         f"'onnx' for a {artifact.kind} artifact")
    return artifact, backend


def check_variant(artifact: Artifact, backend: str, variant: str) -> None:
    """Refuse, in one line, a backend that cannot evaluate ``artifact`` in Mitsuba ``variant``."""
    if backend != "onnx":
        return
    if variant.startswith("scalar"):
        raise InputError(f"variant {variant}: the onnx backend needs a JIT variant (llvm_ad_rgb, llvm_ad_spectral, "
                         f"cuda_*)")
    if "spectral" in variant and artifact.wavelength_range_nm is None:
        raise InputError(f"{artifact.path}: the onnx backend renders an RGB artifact in an RGB variant only (use "
                         f"variant {variant.replace('spectral', 'rgb')}, or backend 'native')")


def wavefront() -> None:
    """Turn Dr.Jit's symbolic loops, calls and conditionals off on this thread, as the onnx backend needs.

    Dr.Jit's flags are per thread and ``mi.load_dict`` builds plugins on worker threads, so call this (or
    load with ``parallel=False``) before loading a scene that uses ``"backend": "onnx"``.
    """
    for flag in (dr.JitFlag.SymbolicLoops, dr.JitFlag.SymbolicCalls, dr.JitFlag.SymbolicConditionals):
        dr.set_flag(flag, False)


def upsampling(rgb) -> tuple[object, float]:
    """(sRGB-model coefficients, scale) of a possibly unbounded linear sRGB colour (see module doc)."""
    rgb = np.maximum(np.asarray(rgb, dtype=np.float64), 0.0)
    scale = 2.0 * float(rgb.max())
    unit = rgb / scale if scale > 0 else rgb
    return mi.srgb_model_fetch(mi.ScalarColor3f(*map(float, unit))), scale


@functools.lru_cache(maxsize=None)
def srgb_model_table() -> tuple[int, np.ndarray]:
    """(res, coefficients [3, res, res, 3]) of Mitsuba's sRGB model at brightness 1/2, the largest channel of
    every scaled colour of :func:`upsampling`.

    The model is rgb2spec's table ``data/srgb.coeff`` that ``srgb_model_fetch`` reads ("SPEC", res, the
    brightness nodes [res], float32 coefficients [3, res, res, res, 3] indexed by the largest channel i, the
    brightness z, then the channels i+2 and i+1 divided by z on res nodes); at z = 1/2 its trilinear lookup is
    the bilinear lookup of this slice (interpolated between the two brightness nodes around 1/2, as it does)."""
    path = Path(str(mi.file_resolver().resolve("data/srgb.coeff")))
    raw = path.read_bytes()
    res = int(np.frombuffer(raw, np.uint32, 1, 4)[0]) if raw[:4] == b"SPEC" and len(raw) >= 8 else 0
    if res < 2 or len(raw) < 8 + 4 * (res + 9 * res ** 3):
        raise BrdfxError(f"{path}: not Mitsuba's sRGB upsampling model (rgb2spec 'SPEC' table)")
    nodes = np.frombuffer(raw, np.float32, res, 8).astype(np.float64)
    data = np.frombuffer(raw, np.float32, 9 * res ** 3, 8 + 4 * res).astype(np.float64).reshape(3, res, res, res, 3)
    z = int(np.clip(np.searchsorted(nodes, 0.5, side="right") - 1, 0, res - 2))
    t = (0.5 - nodes[z]) / (nodes[z + 1] - nodes[z])
    return res, (1.0 - t) * data[:, z] + t * data[:, z + 1]


def gather(values, index):
    """values[index] for a Dr.Jit array of Floats (``dr.gather`` in JIT variants, indexing in scalar ones)."""
    return dr.gather(mi.Float, values, index) if dr.is_jit_v(mi.Float) else values[index]


def upsampled(rgb, wavelengths, table, res: int):
    """Spectrum at ``wavelengths`` of per-lane linear sRGB colours ``rgb`` (Color3f, unbounded, negative parts
    clipped): 2 max(rgb) model(rgb / (2 max(rgb))) as :func:`upsampling`, the coefficients interpolated per lane
    in ``table`` (:func:`srgb_model_table`, flattened) as ``srgb_model_fetch`` interpolates them for one colour
    (its argmax ties and its grey special case included)."""
    r, g, b = (dr.maximum(c, 0.0) for c in (rgb[0], rgb[1], rgb[2]))
    m = dr.maximum(r, dr.maximum(g, b))
    blue, green = b >= dr.maximum(r, g), g >= r  # the model's largest channel i, ties to the later one
    i = dr.select(blue, mi.UInt32(2), dr.select(green, mi.UInt32(1), mi.UInt32(0)))
    scale = (res - 1) / dr.select(m > 0, m, 1.0)
    x = dr.select(blue, r, dr.select(green, b, g)) * scale  # channel i + 1
    y = dr.select(blue, g, dr.select(green, r, b)) * scale  # channel i + 2
    xi, yi = (dr.minimum(mi.UInt32(u), res - 2) for u in (x, y))
    tx, ty = x - mi.Float(xi), y - mi.Float(yi)
    base = ((i * res + yi) * res + xi) * 3

    def coefficient(j):
        at = [gather(table, base + offset + j) for offset in (0, 3, 3 * res, 3 * res + 3)]
        return dr.lerp(dr.lerp(at[0], at[1], tx), dr.lerp(at[2], at[3], tx), ty)

    grey = (r == g) & (g == b)  # the model's special case: a grey is a flat spectrum (coefficients 0)
    coefficients = mi.Vector3f(*(dr.select(grey, 0.0, coefficient(j)) for j in range(3)))
    return dr.select(m > 0, mi.srgb_model_eval(coefficients, wavelengths) * (2.0 * m), 0.0)


def make_plugin():
    """The plugin constructor for Mitsuba's current variant (``mi.register_bsdf("brdfx", ...)``)."""
    Knots = mi.Float if dr.is_jit_v(mi.Float) else dr.scalar.ArrayXf

    class BrdfxBSDF(mi.BSDF):
        """A brdfx artifact (module :mod:`brdfx.mitsuba.bsdf`)."""

        def __init__(self, props):
            mi.BSDF.__init__(self, props)
            self.m_flags = mi.BSDFFlags.GlossyReflection | mi.BSDFFlags.DiffuseReflection | mi.BSDFFlags.FrontSide
            self.m_components = [mi.BSDFFlags.DiffuseReflection | mi.BSDFFlags.FrontSide,
                                 mi.BSDFFlags.GlossyReflection | mi.BSDFFlags.FrontSide]
            if "merl" in props:
                self._init_nbrdf(props["merl"])
                return
            if "filename" not in props:
                raise InputError("the brdfx BSDF needs a 'filename' (an artifact folder <name>.brdfx)")
            requested = props.get("backend", "")
            artifact, self.backend = open_artifact(props["filename"], requested or None)
            self.artifact = artifact
            self.name = artifact.name
            if self.backend == "onnx":
                self._init_onnx()
            else:
                self._init_native(artifact)

        # -- native ----------------------------------------------------------------------------
        def _init_native(self, artifact: Artifact) -> None:
            params = artifact.abc_parameters()
            self.correction = None
            if artifact.kind == "rgb-hybrid":
                self.correction = Correction(HybridParameters.from_dict(artifact.document["model"]["parameters"]))
            self.convention = params.convention
            self.B, self.C, self.eta = (mi.Float(float(v)) for v in (params.B, params.C, params.eta))
            kd, A = params.kd, params.A
            if params.wavelengths_nm is not None and not mi.is_spectral:
                M = srgb_matrix(params.wavelengths_nm)
                kd, A = kd @ M, A @ M
            if params.wavelengths_nm is not None and mi.is_spectral:
                self.mode = "spectral"
                self.wavelengths = [float(w) for w in params.wavelengths_nm]
                self.kd, self.A = Knots([float(v) for v in kd]), Knots([float(v) for v in A])
            else:
                self.mode = "upsampled" if mi.is_spectral else "rgb"
                self.kd, self.A = mi.Color3f(*map(float, kd)), mi.Color3f(*map(float, A))
                if self.correction is not None and mi.is_spectral:
                    self.srgb_res, table = srgb_model_table()
                    self.srgb_table = Knots(table.ravel().astype(np.float32))
            self.parameters_changed([])

        def _host(self, value) -> np.ndarray:
            return np.atleast_1d(np.asarray(value, dtype=np.float64)).ravel()

        def parameters_changed(self, keys=None) -> None:
            kd, A = self._host(self.kd), self._host(self.A)
            B, C, eta = (float(self._host(v)[0]) for v in (self.B, self.C, self.eta))
            if B <= 0 or C <= 0:
                raise InputError(f"{self.name}: B and C must be positive (B={B:g}, C={C:g})")
            self.sampler = LobeSampler(B, C, eta, float(kd.mean()), float(A.mean()), self.convention)
            if self.mode == "upsampled" and self.correction is None:
                self.kd_model, self.A_model = upsampling(kd), upsampling(A)

        def traverse(self, callback) -> None:
            if self.backend != "native":
                return
            colour = (mi.ParamFlags.NonDifferentiable if self.mode == "upsampled"
                      else mi.ParamFlags.Differentiable)
            callback.put("kd", self.kd, colour)
            callback.put("A", self.A, colour)
            for key in ("B", "C", "eta"):
                callback.put(key, getattr(self, key), mi.ParamFlags.Differentiable)

        def _spectral_pair(self, si):
            """(kd, A) as Spectrum at the interaction's wavelengths."""
            if self.mode == "rgb":
                return self.kd, self.A
            if self.mode == "upsampled":
                (ckd, skd), (ca, sa) = self.kd_model, self.A_model
                return (mi.srgb_model_eval(mi.Vector3f(ckd), si.wavelengths) * skd,
                        mi.srgb_model_eval(mi.Vector3f(ca), si.wavelengths) * sa)
            wl = self.wavelengths
            kd, A = [], []
            for c in range(len(si.wavelengths)):
                lam = dr.clip(si.wavelengths[c], wl[0], wl[-1])
                if len(wl) == 1:
                    kd.append(gather(self.kd, 0) + 0.0 * lam)
                    A.append(gather(self.A, 0) + 0.0 * lam)
                    continue
                j = mi.UInt32(0)
                for k in range(1, len(wl) - 1):
                    j = dr.select(lam >= wl[k], mi.UInt32(k), j)
                lo, hi = gather(Knots(wl), j), gather(Knots(wl), j + 1)
                t = (lam - lo) / (hi - lo)
                kd.append(dr.lerp(gather(self.kd, j), gather(self.kd, j + 1), t))
                A.append(dr.lerp(gather(self.A, j), gather(self.A, j + 1), t))
            return mi.Spectrum(kd), mi.Spectrum(A)

        def _f_native(self, si, wo):
            """f (Spectrum, 1/sr): mi's wo is the light direction, si.wi the view."""
            s = lobe(wo, si.wi, self.B, self.C, self.eta, self.convention)
            above = (wo.z > 0) & (si.wi.z > 0)
            if self.correction is None:
                kd, A = self._spectral_pair(si)
                return dr.select(above, kd * (1.0 / math.pi) + A * s, 0.0)
            f = (self.kd * (1.0 / math.pi) + self.A * s) * mi.Color3f(*self.correction.gain(wo, si.wi))
            if self.mode == "upsampled":
                f = upsampled(f, si.wavelengths, self.srgb_table, self.srgb_res)
            return dr.select(above, f, 0.0)

        # -- onnx ------------------------------------------------------------------------------
        def _init_onnx(self) -> None:
            check_variant(self.artifact, self.backend, mi.variant())
            self.span = self.artifact.wavelength_range_nm
            wavefront()
            self.model = Model(self.artifact)
            if self.span is not None and not mi.is_spectral:
                self.bands = self.artifact.band_wavelengths_nm
                self.to_rgb = srgb_matrix(self.bands)
            # sampling: the ABC parameters (of a hybrid: its ABC part) when the artifact has them, else a broad
            # lobe and cosine
            if self.artifact.kind in FLOAT64_KINDS:
                self.sampler = LobeSampler.of(self.artifact.abc_parameters())
            else:
                self.sampler = LobeSampler(100.0, 1.5, 1.5, 0.5, 0.5, "chitnis2024")

        def _f_onnx(self, si, wo):
            if dr.flag(dr.JitFlag.SymbolicScope):
                raise InputError("the onnx backend runs in wavefront mode: call brdfx.mitsuba.wavefront() before "
                                 "mi.load_dict (Dr.Jit's flags are per thread), or load with parallel=False")
            n = max(dr.width(si.wi), dr.width(wo), dr.width(si.wavelengths) if mi.is_spectral else 1)
            light = np.broadcast_to(np.asarray(wo, dtype=np.float32).reshape(3, -1).T, (n, 3))
            view = np.broadcast_to(np.asarray(si.wi, dtype=np.float32).reshape(3, -1).T, (n, 3))
            if mi.is_spectral:
                k = len(si.wavelengths)
                lam = np.broadcast_to(np.asarray(si.wavelengths, dtype=np.float32).reshape(k, -1).T, (n, k))
                lam = np.clip(lam, *self.span)
                f = self.model.evaluate_directions(np.repeat(light, k, axis=0), np.repeat(view, k, axis=0),
                                                   lam.reshape(-1)).reshape(n, k)
                return mi.Spectrum([mi.Float(np.ascontiguousarray(f[:, c])) for c in range(k)])
            if self.span is not None:
                m = len(self.bands)
                f = self.model.evaluate_directions(np.repeat(light, m, axis=0), np.repeat(view, m, axis=0),
                                                   np.tile(self.bands, n)).reshape(n, m).astype(np.float64)
                f = (f @ self.to_rgb).astype(np.float32)
            else:
                f = self.model.evaluate_directions(light, view)
            return mi.Color3f([mi.Float(np.ascontiguousarray(f[:, c])) for c in range(3)])

        # -- Neural-BRDF reference --------------------------------------------------------------
        def _init_nbrdf(self, name: str) -> None:
            if mi.is_spectral:
                raise InputError(f"merl/{name}: the Neural-BRDF reference is RGB; use an RGB variant")
            self.layers = nbrdf.network(name)
            self.name, self.backend = f"merl/{name}", "nbrdf"
            p = loew2012_parameters(name)  # its published ABC fit is a good importance function
            self.sampler = LobeSampler.of(p)

        def _f_nbrdf(self, si, wo):
            return mi.Color3f(nbrdf.evaluate(self.layers, wo, si.wi))

        # -- the BSDF interface ----------------------------------------------------------------
        def _value(self, si, wo):
            f = {"onnx": self._f_onnx, "nbrdf": self._f_nbrdf}.get(self.backend, self._f_native)(si, wo)
            return f * dr.maximum(wo.z, 0.0)

        def eval(self, ctx, si, wo, active=True):
            return dr.select(active & (si.wi.z > 0) & (wo.z > 0), self._value(si, wo), 0.0)

        def pdf(self, ctx, si, wo, active=True):
            return dr.select(active, self.sampler.pdf(wo, si.wi), 0.0)

        def eval_pdf(self, ctx, si, wo, active=True):
            return self.eval(ctx, si, wo, active), self.pdf(ctx, si, wo, active)

        def sample(self, ctx, si, sample1, sample2, active=True):
            use_lobe = sample1 < self.sampler.p_lobe
            h = self.sampler.sample_half(mi, sample2)
            reflected = mi.reflect(si.wi, h)
            cosine = mi.warp.square_to_cosine_hemisphere(sample2)
            bs = dr.zeros(mi.BSDFSample3f)
            bs.wo = dr.select(use_lobe, reflected, cosine)
            bs.pdf = self.sampler.pdf(bs.wo, si.wi)
            bs.eta = 1.0
            bs.sampled_type = dr.select(use_lobe, mi.UInt32(+mi.BSDFFlags.GlossyReflection),
                                        mi.UInt32(+mi.BSDFFlags.DiffuseReflection))
            bs.sampled_component = dr.select(use_lobe, mi.UInt32(1), mi.UInt32(0))
            ok = active & (si.wi.z > 0) & (bs.wo.z > 0) & (bs.pdf > 0)
            weight = self._value(si, bs.wo) / dr.select(ok, bs.pdf, 1.0)
            return bs, dr.select(ok, weight, 0.0)

        def to_string(self) -> str:
            return f"BrdfxBSDF[name={self.name!r}, backend={self.backend}]"

    return BrdfxBSDF
