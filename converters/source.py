"""What an export converts: the artifacts behind a material name, measurement file or artifact folder.

An :class:`ExportJob` holds the RGB ABC artifact (for USD, MaterialX, the preview lobes), the spectral
one (for EXR) and the fitted fallback surfaces (computed once, reported by ``brdfx export``). Converters
read it; none writes to it except through those cached fits.

A spectral ABC converts to RGB exactly: with the lobe shape (B, C, eta) shared by all bands, f is
linear in kd_lambda and A_lambda, so Eq. 2 applied to kd and A gives the RGB ABC of the Eq. 2 RGB of f.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from brdfx.artifact.format import RGB_KINDS
from brdfx.errors import BrdfxError, InputError
from brdfx.model.abc import ABCParameters
from brdfx.model.colour import spectral_to_linear_srgb
import brdfx.pipeline as pipeline
from brdfx.pipeline import memo


SPECTRAL_ABC_KINDS = ("spectral-abc", "hybrid")
"""Spectral kinds with a spectral ABC (a hybrid's is its physics part: USD and MaterialX get its lobe,
without the hybrid's angle-dependent hue, which only the ONNX graph and the EXR tables carry)."""


@dataclass
class ExportJob:
    name: str
    stem: str
    rgb: object | None  # brdfx.artifact.document.Artifact of kind "abc" or "rgb-hybrid"
    spectral: object | None  # brdfx.artifact.document.Artifact of kind "spectral-abc", "hybrid" or "mlp"
    options: dict = field(default_factory=dict)
    fits: dict = field(default_factory=dict)

    @property
    def primary(self):
        return self.rgb if self.rgb is not None else self.spectral

    @property
    def artifact_id(self) -> str:
        return self.primary.id

    @property
    def provenance(self) -> dict:
        return self.primary.provenance

    @property
    def has_abc(self) -> bool:
        return self.rgb is not None or (self.spectral is not None and self.spectral.kind in SPECTRAL_ABC_KINDS)

    def require_spectral(self) -> None:
        if self.spectral is None:
            raise InputError(f"{self.name}: has no spectral data, and EXR export needs a spectral model (use gold, "
                             f"gonio, cn, mag, a spectral measurement file or a spectral artifact)")

    def surface_fit(self):
        """The metallic-workflow surface (UsdPreviewSurface, OpenPBR) fitted to this job's RGB ABC (cached by
        artifact id)."""
        from .lobe_fit import SurfaceFit, fit_surface

        if "surface" not in self.fits:
            params = self.rgb_parameters("USD/MaterialX")
            self.fits["surface"] = SurfaceFit.from_dict(memo("surface-fit", self.artifact_id,
                                                             lambda: fit_surface(params).to_dict()))
        return self.fits["surface"]

    def rgb_parameters(self, what: str):
        """RGB ABC parameters for ``what`` (a format name), from the RGB or spectral ABC artifact."""
        if self.rgb is not None:
            return self.rgb.abc_parameters()
        if self.spectral is not None and self.spectral.kind in SPECTRAL_ABC_KINDS:
            return spectral_to_rgb_parameters(self.spectral.abc_parameters())
        raise InputError(f"{self.name}: {what} export needs an ABC artifact (this is a {self.primary.kind} artifact)")


def spectral_to_rgb_parameters(params):
    """The RGB ABC (Eq. 2 applied to kd and A) of a spectral ABC; exact, see the module doc."""

    return ABCParameters(kd=spectral_to_linear_srgb(params.kd, params.wavelengths_nm),
                         A=spectral_to_linear_srgb(params.A, params.wavelengths_nm),
                         B=params.B, C=params.C, eta=params.eta, convention=params.convention)


def resolve(source: str, options: dict | None = None, *, require_spectral: bool = False) -> ExportJob:
    """The job for an artifact folder, or for a material name / measurement file (fitted and cached).

    With ``require_spectral`` a source without spectral data is refused before anything is fitted.
    An artifact that fails validation (any check of ``brdfx validate``) is unusable input here (exit code 2).
    """
    options = dict(options or {})
    path = Path(source)
    if pipeline.names_an_artifact(source):
        from brdfx.artifact.validate import validated_artifact

        try:
            art = validated_artifact(path)
        except BrdfxError as exc:
            raise InputError(str(exc)) from None
        stem = pipeline.material_stem(art.name)
        job = ExportJob(source, stem, art, None, options) if art.kind in RGB_KINDS else \
            ExportJob(source, stem, None, art, options)
        if require_spectral:
            job.require_spectral()
        return job

    material = pipeline.MaterialSource(source)  # hashed once, read at most once
    job = ExportJob(source, pipeline.material_stem(source), None, None, options)
    if require_spectral and not material.is_spectral:
        job.require_spectral()
    job.rgb = pipeline.material_artifact(material)
    if material.is_spectral:
        job.spectral = pipeline.material_artifact(material, spectral=True)
    return job

