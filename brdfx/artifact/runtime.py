"""Evaluating artifacts with onnxruntime: ``brdfx.load(path)`` returns a :class:`Model`.

:func:`load` refuses an artifact ``brdfx validate`` would refuse; the session is built from the checked
bytes of the artifact's graph (never from a path) on the CPU provider, the graph run as written
(:func:`brdfx.artifact.document._session`). Inputs must be finite float32 numbers (in-plane angles within ±90°) and fit the signature;
spectral models refuse wavelengths outside the range they are defined on (the graph itself would
clamp to the nearest tabulated wavelength).

A batch runs in chunks spread over ``threads`` worker threads, each with a single-threaded session of
its own (two threads sharing one session scale 1.5-1.7x on 2 cores, with one each 1.9x): at most
:data:`CHUNK_ROWS` rows per chunk, so a chunk's intermediate tensors stay in the core's cache, and from
:data:`SPLIT_ROWS` rows up the batch is split into one contiguous part per thread, every chunk written
straight into the result (see ``benchmarks/bench_onnx.py``).
"""

from __future__ import annotations

import os
from concurrent.futures import ThreadPoolExecutor

import numpy as np

from brdfx.artifact.checks import check_contents, checked_before, remember_checked
from brdfx.artifact.document import Artifact, _session, load_artifact, run_session
from brdfx.errors import InputError, InvalidArtifactError, GraphRunError, as_invalid_artifact

FLOAT32_MAX = float(np.finfo(np.float32).max)
MAX_ANGLE_DEG = 90.0
"""In-plane angles beyond ±MAX_ANGLE_DEG (or not finite) are refused."""
CHUNK_ROWS = 32768
"""Most rows per ``session.run`` (cache-sized intermediate tensors)."""
SPLIT_ROWS = 32768
"""Fewest rows a batch must have to be split over the threads. Measured on 2 idle cores (RGB ABC graph):
a second thread costs 0.64x at 1e4 rows and 0.84x at 2e4 (hand-off and the GIL outweigh ~0.2 ms of
work), gains 1.09x at 4e4, 1.3x at 6.5e4 and 1.4x from 2e5 rows."""


class Model:
    """An artifact with an onnxruntime session: ``evaluate``, ``evaluate_directions``, ``evaluate_inplane``."""

    def __init__(self, artifact: Artifact, threads: int | None = None):
        self.artifact = artifact
        self.threads = max(1, threads or os.cpu_count() or 1)
        with as_invalid_artifact():
            self.session = _session(artifact.onnx_bytes, 1)
        self._pool: ThreadPoolExecutor | None = None
        self._sessions = [self.session]  # part k of a split batch runs on session k (made when first needed)
        self.input_names = [i.name for i in self.session.get_inputs()]
        expected = [t["name"] for t in artifact.document["signature"]["inputs"]]
        if self.input_names != expected:
            raise InvalidArtifactError(f"{artifact.path}: the graph's inputs {self.input_names} differ from the "
                             f"signature's {expected}")

    def __repr__(self) -> str:
        return f"Model({self.artifact.name!r}, kind={self.artifact.kind}, signature={self.artifact.signature})"

    def evaluate(self, **inputs: np.ndarray) -> np.ndarray:
        """f (float32 [N, C]) for the signature's named inputs."""
        missing = set(self.input_names) - set(inputs)
        extra = set(inputs) - set(self.input_names)
        if missing or extra:
            raise InputError(f"{self.artifact.name}: inputs must be exactly {', '.join(self.input_names)}")
        feed = {k: self._float32(k, inputs[k]) for k in self.input_names}
        n = {len(v) if v.ndim else -1 for v in feed.values()}
        if len(n) != 1:
            raise InputError(f"{self.artifact.name}: inputs have different lengths")
        for spec in self.artifact.document["signature"]["inputs"]:
            shape = feed[spec["name"]].shape
            if len(shape) != len(spec["shape"]) or tuple(shape[1:]) != tuple(spec["shape"][1:]):
                raise InputError(f"{self.artifact.name}: input {spec['name']} has shape {list(shape)}, "
                                 f"expected {spec['shape']}")
        if "wavelength_nm" in feed:
            self._check_wavelengths(feed["wavelength_nm"])
        rows = n.pop()
        parts = self.threads if rows >= SPLIT_ROWS else 1
        chunks = parts * -(-rows // (parts * CHUNK_ROWS))  # as many per thread
        if chunks == 1:
            for name, value in feed.items():
                self._check_finite(name, value)
            return self._run(feed, rows)
        return self._run_chunked(feed, rows, -(-rows // chunks), parts)

    def _check_finite(self, name: str, value: np.ndarray) -> None:
        if not np.isfinite(value).all():
            raise InputError(f"{self.artifact.name}: input {name} holds {value[~np.isfinite(value)].flat[0]:g} "
                             f"(finite float32 numbers needed)")

    def _float32(self, name: str, value) -> np.ndarray:
        """``value`` as float32, refused (one line) unless every element is a float32 number; a float32 array
        is taken as it is (the renderer's case: no copy) and checked finite chunk by chunk as it runs."""
        if isinstance(value, np.ndarray) and value.dtype == np.float32:
            return value
        try:
            wide = np.asarray(value, dtype=np.float64)
        except (TypeError, ValueError, OverflowError):
            raise InputError(f"{self.artifact.name}: input {name} is not an array of numbers") from None
        outside = ~(np.abs(wide) <= FLOAT32_MAX)
        if outside.any():
            raise InputError(f"{self.artifact.name}: input {name} holds {wide[outside].flat[0]:g} "
                             f"(finite float32 numbers needed)")
        return wide.astype(np.float32)

    @property
    def channels(self) -> int:
        return self.artifact.document["signature"]["outputs"][0]["shape"][1]

    def _run(self, feed: dict[str, np.ndarray], rows: int) -> np.ndarray:
        """One ``session.run``; the output must be [rows, C] as the signature says."""
        f = run_session(self.session, feed, str(self.artifact.path))
        if f.shape != (rows, self.channels):
            raise GraphRunError(f"{self.artifact.path}: the graph returned f of shape {list(f.shape)} for "
                                f"{rows} rows (the signature says [N, {self.channels}])")
        return f

    def _run_chunked(self, feed: dict[str, np.ndarray], rows: int, size: int, parts: int) -> np.ndarray:
        """Chunks of ``size`` rows in ``parts`` contiguous runs of as many chunks (the calling thread takes the
        first, pool threads the others, each on its own session), each chunk's output written in place (an
        IO binding of the signature's shape [rows, C])."""
        out = np.empty((rows, self.channels), dtype=np.float32)
        per_part = -(-rows // size) // parts
        edges = [min(rows, k * per_part * size) for k in range(parts)] + [rows]
        with as_invalid_artifact():
            self._sessions += [_session(self.artifact.onnx_bytes, 1) for _ in range(parts - len(self._sessions))]

        def work(session, lo: int, hi: int) -> None:
            binding = session.io_binding()
            for start in range(lo, hi, size):
                stop = min(start + size, hi)
                self._run_into(session, binding, {k: v[start:stop] for k, v in feed.items()}, out[start:stop])

        if parts > 1 and self._pool is None:
            self._pool = ThreadPoolExecutor(self.threads - 1, thread_name_prefix="brdfx-eval")
        running = [self._pool.submit(work, self._sessions[k], edges[k], edges[k + 1]) for k in range(1, parts)]
        try:
            work(self.session, edges[0], edges[1])
        finally:
            for future in running:
                future.result()
        return out

    def _run_into(self, session, binding, chunk: dict[str, np.ndarray], part: np.ndarray) -> None:
        """One chunk through an IO binding, its output ``f`` written into ``part`` (rows of the result)."""
        for name, value in chunk.items():
            self._check_finite(name, value)  # (which also brings the chunk into the cache)
            binding.bind_cpu_input(name, value)
        binding.bind_output("f", "cpu", 0, np.float32, list(part.shape), part.ctypes.data)
        try:
            session.run_with_iobinding(binding)
        except Exception as exc:  # onnxruntime's Fail / RuntimeException / InvalidArgument (a wrong shape too)
            raise GraphRunError(f"{self.artifact.path}: onnxruntime cannot evaluate the graph: "
                                f"{' '.join(str(exc).split())[:300]}") from None

    def _check_wavelengths(self, wavelength_nm: np.ndarray) -> None:
        span = self.artifact.wavelength_range_nm
        if span is None:
            return
        lo, hi = span
        outside = (wavelength_nm < np.float32(lo)) | (wavelength_nm > np.float32(hi)) | ~np.isfinite(wavelength_nm)
        if outside.any():
            bad = float(wavelength_nm[np.argmax(outside)])
            raise InputError(f"{self.artifact.name}: wavelength {bad:g} nm is outside the model's "
                             f"{lo:g}-{hi:g} nm")

    def _rows(self, **arrays: np.ndarray) -> int:
        """The common row count of per-row inputs (length 1 broadcasts); a one-line error otherwise."""
        lengths = {k: len(v) for k, v in arrays.items()}
        n = max(lengths.values())
        if any(m not in (1, n) for m in lengths.values()):
            raise InputError(f"{self.artifact.name}: inputs of different lengths cannot be paired "
                             f"({', '.join(f'{k} {m}' for k, m in lengths.items())})")
        return n

    def evaluate_directions(self, wi: np.ndarray, wo: np.ndarray, wavelength_nm=None) -> np.ndarray:
        """f [N, C] for unit directions [N, 3] (direction signature only).

        Rows broadcast: one direction pair with N wavelengths gives a spectrum, one wavelength serves N pairs.
        """
        if self.artifact.signature != "direction":
            raise InputError(f"{self.artifact.name}: an {self.artifact.signature} model takes angles, not directions "
                             f"(use evaluate_inplane)")
        wi, wo = np.atleast_2d(wi), np.atleast_2d(wo)
        if "wavelength_nm" in self.input_names:
            if wavelength_nm is None:
                raise InputError(f"{self.artifact.name}: a spectral model needs wavelength_nm")
            wl = np.atleast_1d(np.asarray(wavelength_nm, dtype=np.float64))
            n = self._rows(wi=wi, wo=wo, wavelength_nm=wl)
            wl = np.ascontiguousarray(np.broadcast_to(wl, (n,)))
        elif wavelength_nm is not None:
            raise InputError(f"{self.artifact.name}: an RGB model takes no wavelength")
        else:
            n = self._rows(wi=wi, wo=wo)
        if wi.ndim == 2 and wo.ndim == 2 and wi.shape[1:] == wo.shape[1:]:
            wi, wo = (np.ascontiguousarray(a if len(a) == n else np.broadcast_to(a, (n, *a.shape[1:])))
                      for a in (wi, wo))
        inputs = {"wi": wi, "wo": wo}
        if "wavelength_nm" in self.input_names:
            inputs["wavelength_nm"] = wl
        return self.evaluate(**inputs)

    def evaluate_inplane(self, theta_i_deg, theta_r_deg, wavelength_nm=None) -> np.ndarray:
        """f [N, C] at signed in-plane angles in degrees (both signatures)."""
        rows = {"theta_i_deg": np.atleast_1d(np.asarray(theta_i_deg, dtype=np.float64)),
                "theta_r_deg": np.atleast_1d(np.asarray(theta_r_deg, dtype=np.float64))}
        if wavelength_nm is not None:
            rows["wavelength_nm"] = np.atleast_1d(np.asarray(wavelength_nm, dtype=np.float64))
        n = self._rows(**rows)
        rows = {k: np.ascontiguousarray(np.broadcast_to(v, (n,))) for k, v in rows.items()}
        for key in ("theta_i_deg", "theta_r_deg"):
            outside = ~(np.abs(rows[key]) <= MAX_ANGLE_DEG)
            if outside.any():
                raise InputError(f"{self.artifact.name}: {key} = {rows[key][outside][0]:g} is not a signed in-plane "
                                 f"angle within ±{MAX_ANGLE_DEG:g}°")
        if self.artifact.signature == "direction":
            from brdfx.model.geometry import inplane_directions

            return self.evaluate_directions(*inplane_directions(rows["theta_i_deg"], rows["theta_r_deg"]),
                                            wavelength_nm=rows.get("wavelength_nm"))
        if wavelength_nm is None:
            raise InputError(f"{self.artifact.name}: an in-plane model needs wavelength_nm")
        limit = trained_angle_limit(self.artifact)
        worst = float(max(np.abs(rows["theta_i_deg"]).max(), np.abs(rows["theta_r_deg"]).max()))
        if limit is not None and worst > limit + 1e-9:
            raise InputError(f"{self.artifact.name}: {worst:g}° is beyond the ±{limit:g}° the MLP was trained on "
                             f"(no extrapolation in angle)")
        return self.evaluate(**rows)


def trained_angle_limit(artifact) -> float | None:
    """The largest |theta_i| an MLP was trained or tested on (the split its artifact records), beyond which
    it is not evaluated; None for a model without one (ABC kinds hold everywhere)."""
    training = artifact.document["model"].get("training") if artifact.kind == "mlp" else None
    split = training.get("split") if isinstance(training, dict) else None
    if not isinstance(split, dict):  # a hand-made artifact may record no split
        return None
    angles = [*split.get("train_incident_angles_deg", []), *split.get("test_incident_angles_deg", [])]
    return max(abs(a) for a in angles) if angles else None


def load(path: str | os.PathLike, threads: int | None = None) -> Model:
    """Load the artifact at ``path``, refuse it if ``brdfx validate`` would
    (:mod:`brdfx.artifact.checks`, once per content), and open an onnxruntime session on its graph.

    ``threads``: worker threads a batch is spread over (default: the number of CPUs; 1 runs every batch
    in the calling thread).
    """
    artifact = load_artifact(path)
    if checked_before(artifact):
        return Model(artifact, threads)
    model = check_contents(artifact, lambda a: Model(a, threads))[1]
    remember_checked(artifact)
    return model
