"""The spectral MLP of Objective B (Section 4.2): f(theta_i, theta_r, lambda) from in-plane spectral data.

The network follows the paper: inputs theta_i, theta_r and the wavelength, three hidden layers of 10
nodes, output the BRDF (1/sr). Choices the paper leaves open, fixed here:

* **Inputs** are normalised inside the network: theta/60° for both angles (the plans' ±60° limits map
  to ±1) and (lambda - 550 nm)/150 nm (400-700 nm maps to ±1).
* **Activation**: tanh after each hidden layer (smooth, so the predicted curves are smooth in every input).
* **Output**: f = s · exp(z), with s the mean training value, fixed before training: f > 0 always, and
  the last layer works in log f, so one network spans the peak and the diffuse floor (two to three
  decades). softplus in place of exp was tried: equal on ``gold`` and ten times worse in the glossy
  region on ``gonio`` with gamma = 0.
* **Loss**: Eq. 6 on f itself, L = 1/N sum exp(-gamma |theta_i - theta_r|) (f_mea - f_pred)^2, gamma = 3
  by default. The unit of |theta_i - theta_r| decides what Eq. 6 does. Eq. 6 prints the angles in
  degrees; taken literally (``gamma_unit="deg"``) the weight is e^-3 = 0.05 at 1° from the mirror
  direction and 3·10^-7 at 5°, so only the samples within about 2° of theta_r = theta_i train the
  network, which is then unconstrained across the rest of the glossy and the whole diffuse region (on
  the simulated gold: median glossy Eq. 5 of 0.39 at 500 nm, curves far off the data away from the peak).
  The paper's own result for its Gold (Fig. 11: 12 % at 500 nm, with plausible curves in Fig. 10) is
  what the radian reading gives (0.09 here), so the default is ``gamma_unit="rad"`` (gamma = 3/rad =
  0.052/°: weight 0.69 at 7°, 0.04 at 60°); ``gamma=0`` is the plain MSE.
* **Optimiser**: Adam, learning rate 0.01 decayed exponentially by ``lr_decay`` (0.95) after every
  epoch (0.01 -> 2.3·10^-3 in the 30th epoch); minibatches of 256 shuffled samples; 30 epochs.
* **Split** (Table 2): test incident angles -50, -35, -20, -5, 10, 25, 40, 55°; training on every other
  incident angle of the measurement (on DS1: the other 17 angles of the 5° grid in [-60°, 60°]). The
  weights with the lowest test loss (Eq. 6 on the test angles, evaluated after every epoch) are kept,
  as in the paper; the test set therefore also selects the epoch, which the paper does too.
* **Determinism**: a seed sets the initial weights and the shuffling; training runs single-threaded with
  torch's deterministic algorithms, so one seed gives bit-identical weights.
* **ONNX**: :func:`export_onnx` writes the graph with ``onnx.helper`` (:mod:`brdfx.artifact.onnx_mlp`);
  ``torch.onnx.export`` gives the same function (checked to 2e-6 in the tests) in seconds rather than ms.

torch is imported inside the functions that need it, so importing this module stays cheap.
"""

from __future__ import annotations

import functools
import io
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from brdfx.artifact.document import Artifact, load_artifact, write_artifact
from brdfx.errors import InputError
from brdfx.measurement.core import Measurement

TABLE2_TEST_INCIDENT_DEG = (-50.0, -35.0, -20.0, -5.0, 10.0, 25.0, 40.0, 55.0)
"""Table 2's test incident angles; every other incident angle of a measurement is used for training."""

ANGLE_SCALE_DEG = 60.0
WAVELENGTH_CENTER_NM = 550.0
WAVELENGTH_SCALE_NM = 150.0
HIDDEN_LAYERS = (10, 10, 10)
GAMMA_UNITS = {"deg": 1.0, "rad": float(np.pi / 180.0)}
"""Unit of |theta_i - theta_r| in Eq. 6 -> factor applied to the difference in degrees."""
INPUT_NAMES = ("theta_i_deg", "theta_r_deg", "wavelength_nm")
OUTPUT_NAME = "f"


@dataclass(frozen=True)
class TrainingConfig:
    """Hyper-parameters of one training run (defaults: the paper's, plus the choices listed above)."""

    gamma: float = 3.0
    gamma_unit: str = "rad"
    epochs: int = 30
    seed: int = 0
    learning_rate: float = 0.01
    lr_decay: float = 0.95
    batch_size: int = 256

    def __post_init__(self) -> None:
        if not (np.isfinite(self.gamma) and self.gamma >= 0):
            raise InputError(f"gamma must be finite and >= 0, not {self.gamma}")
        if self.gamma_unit not in GAMMA_UNITS:
            raise InputError(f"gamma unit must be one of {', '.join(GAMMA_UNITS)}, not {self.gamma_unit!r}")
        if self.epochs < 1:
            raise InputError(f"epochs must be at least 1, not {self.epochs}")
        if self.batch_size < 1:
            raise InputError(f"batch size must be at least 1, not {self.batch_size}")
        if not (0 < self.lr_decay <= 1) or not (self.learning_rate > 0):
            raise InputError("learning rate must be > 0 and its decay in (0, 1]")


@dataclass(frozen=True)
class Split:
    """A measurement divided by incident angle into training and test parts (Table 2)."""

    train: Measurement
    test: Measurement

    @property
    def train_angles(self) -> np.ndarray:
        return self.train.incident_angles

    @property
    def test_angles(self) -> np.ndarray:
        return self.test.incident_angles


def require_spectral(measurement: Measurement) -> None:
    """A one-line error unless the measurement has spectral channels (the MLP's input is a wavelength)."""
    if not measurement.is_spectral:
        raise InputError(f"measurement {measurement.name!r}: the spectral MLP needs spectral values "
                         f"(wavelength channels), this one has {', '.join(measurement.channels)}")


def table2_split(measurement: Measurement,
                 test_angles: tuple[float, ...] = TABLE2_TEST_INCIDENT_DEG) -> Split:
    """Training = incident angles not in ``test_angles``, test = those in it (Table 2 by default)."""
    ti = measurement.theta_i
    is_test = np.isin(np.round(ti, 6), np.round(np.asarray(test_angles, dtype=np.float64), 6))
    if not is_test.any():
        raise InputError(f"measurement {measurement.name!r}: none of the test incident angles "
                         f"{', '.join(f'{a:g}' for a in test_angles)}° is present, nothing to test on")
    if is_test.all():
        raise InputError(f"measurement {measurement.name!r}: every incident angle is a test angle, "
                         f"nothing is left to train on")
    return Split(train=measurement.subset(~is_test), test=measurement.subset(is_test))


def flatten_samples(measurement: Measurement) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(theta_i, theta_r, wavelength, f), each [N·C]: one sample per (angle pair, wavelength)."""
    require_spectral(measurement)
    n, c = measurement.values.shape
    ti = np.repeat(measurement.theta_i, c)
    tr = np.repeat(measurement.theta_r, c)
    lam = np.tile(measurement.wavelengths_nm, n)
    return ti, tr, lam, measurement.values.reshape(-1)


def eq6_weights(theta_i_deg: np.ndarray, theta_r_deg: np.ndarray, gamma: float, unit: str) -> np.ndarray:
    """The Eq. 6 sample weight exp(-gamma |theta_i - theta_r|), the angle difference in ``unit``
    (``deg`` as Eq. 6 prints it, or ``rad``; see the module docstring)."""
    diff = np.abs(np.asarray(theta_i_deg, np.float64) - np.asarray(theta_r_deg, np.float64))
    return np.exp(-gamma * diff * GAMMA_UNITS[unit])


def eq6_loss(f_pred, f_mea, weights):
    """Eq. 6: mean of weights · (f_mea - f_pred)^2 (torch tensors of one shape)."""
    return (weights * (f_mea - f_pred) ** 2).mean()


@functools.cache
def _network_class():
    import torch

    class SpectralMLP(torch.nn.Module):
        """(theta_i_deg, theta_r_deg, wavelength_nm) [N] each -> f [N, 1] in 1/sr."""

        def __init__(self, output_scale: float):
            super().__init__()
            sizes = (3, *HIDDEN_LAYERS)
            layers: list[torch.nn.Module] = []
            for a, b in zip(sizes[:-1], sizes[1:]):
                layers += [torch.nn.Linear(a, b), torch.nn.Tanh()]
            layers.append(torch.nn.Linear(sizes[-1], 1))
            self.layers = torch.nn.Sequential(*layers)
            self.register_buffer("output_scale", torch.tensor(float(output_scale), dtype=torch.float32))

        @staticmethod
        def normalise(theta_i_deg, theta_r_deg, wavelength_nm):
            """The network's input x [N, 3] in about [-1, 1]."""
            return torch.stack([theta_i_deg / ANGLE_SCALE_DEG, theta_r_deg / ANGLE_SCALE_DEG,
                                (wavelength_nm - WAVELENGTH_CENTER_NM) / WAVELENGTH_SCALE_NM], dim=1)

        def head(self, x):
            """f [N, 1] from normalised inputs."""
            return self.output_scale * torch.exp(self.layers(x))

        def forward(self, theta_i_deg, theta_r_deg, wavelength_nm):
            return self.head(self.normalise(theta_i_deg, theta_r_deg, wavelength_nm))

    return SpectralMLP


def build_network(output_scale: float, seed: int = 0):
    """A freshly initialised network (torch's default Linear initialisation under ``seed``)."""
    import torch

    torch.manual_seed(seed)
    return _network_class()(output_scale)


@dataclass
class MLPResult:
    """A trained network with its configuration, loss history, the ranges it was trained on and the
    training measurement's name and provenance (carried into the artifact by :meth:`to_artifact`)."""

    network: object
    config: TrainingConfig
    history: list[dict] = field(default_factory=list)
    best_epoch: int = 0
    train_angles: np.ndarray = field(default_factory=lambda: np.zeros(0))
    test_angles: np.ndarray = field(default_factory=lambda: np.zeros(0))
    wavelengths_nm: np.ndarray = field(default_factory=lambda: np.zeros(0))
    n_train_samples: int = 0
    n_test_samples: int = 0
    seconds: float = 0.0
    measurement: str = ""
    provenance: dict = field(default_factory=dict)

    @property
    def best(self) -> dict:
        return self.history[self.best_epoch - 1]

    def predict(self, theta_i_deg: np.ndarray, theta_r_deg: np.ndarray, wavelength_nm: np.ndarray) -> np.ndarray:
        """f [N] (float32 network, returned as float64) at flat arrays of inputs."""
        import torch

        args = [torch.as_tensor(np.asarray(a, np.float32).reshape(-1)) for a in
                np.broadcast_arrays(theta_i_deg, theta_r_deg, wavelength_nm)]
        with torch.no_grad():
            return self.network(*args).numpy()[:, 0].astype(np.float64)

    def predict_grid(self, theta_i_deg: np.ndarray, theta_r_deg: np.ndarray, wavelengths_nm: np.ndarray) -> np.ndarray:
        """f [N, C] at N angle pairs and C wavelengths."""
        ti, tr = (np.asarray(a, np.float64).reshape(-1) for a in (theta_i_deg, theta_r_deg))
        lam = np.asarray(wavelengths_nm, np.float64).reshape(-1)
        c = len(lam)
        return self.predict(np.repeat(ti, c), np.repeat(tr, c), np.tile(lam, len(ti))).reshape(len(ti), c)

    def predict_measurement(self, measurement: Measurement) -> np.ndarray:
        """f [N, C] on a spectral measurement's angle pairs and wavelengths."""
        require_spectral(measurement)
        return self.predict_grid(measurement.theta_i, measurement.theta_r, measurement.wavelengths_nm)

    @property
    def wavelength_range_nm(self) -> tuple[float, float]:
        """The trained wavelengths' span; evaluation outside it is refused (no spectral extrapolation)."""
        return float(self.wavelengths_nm.min()), float(self.wavelengths_nm.max())

    def model_dict(self) -> dict:
        """The artifact's ``model`` (``schemas/mlp-artifact.schema.json``): architecture, training, range."""
        import torch

        c = self.config
        return {
            "architecture": {
                "layers": [3, *HIDDEN_LAYERS, 1], "activation": "tanh", "output_activation": "exp",
                "input_normalisation": {"inputs": list(INPUT_NAMES), "offset": [0.0, 0.0, WAVELENGTH_CENTER_NM],
                                        "scale": [ANGLE_SCALE_DEG, ANGLE_SCALE_DEG, WAVELENGTH_SCALE_NM]},
                "output_transform": f"f = {float(self.network.output_scale):.9g} * exp(z)",
                "parameters": int(sum(p.numel() for p in self.network.parameters())),
            },
            "training": {
                "loss": f"Eq. 6: mean of exp(-gamma |theta_i - theta_r|) (f_mea - f_pred)^2, "
                        f"|theta_i - theta_r| in {'degrees' if c.gamma_unit == 'deg' else 'radians'}",
                "gamma": c.gamma, "epochs": c.epochs, "batch_size": c.batch_size,
                "optimizer": f"Adam, learning rate {c.learning_rate:g} x {c.lr_decay:g}^epoch (exponential decay "
                             f"per epoch); weights of the epoch with the lowest test loss ({self.best_epoch})",
                "learning_rate": c.learning_rate,
                "split": {"rule": "Table 2: test incident angles held out, every other incident angle trains",
                          "train_incident_angles_deg": [float(a) for a in self.train_angles],
                          "test_incident_angles_deg": [float(a) for a in self.test_angles]},
                "seed": c.seed, "train_samples": self.n_train_samples, "validation_samples": self.n_test_samples,
                "final_loss": self.best["test_loss"], "duration_s": round(self.seconds, 3),
                "torch_version": torch.__version__, "exporter": "onnx.helper (brdfx.artifact.onnx_mlp)",
            },
            "wavelength_range_nm": list(self.wavelength_range_nm),
        }

    def loss_metrics(self) -> dict:
        """Eq. 6 at the kept epoch, for an artifact's ``metrics``."""
        return {"best_epoch": self.best_epoch, "train_loss_eq6": self.best["train_loss"],
                "test_loss_eq6": self.best["test_loss"]}

    def onnx_bytes(self) -> bytes:
        """The network as an in-plane-signature ONNX model (see :func:`export_onnx`)."""
        return export_onnx(self.network)

    def to_artifact(self, path: str | os.PathLike, *, name: str | None = None,
                    metrics: dict | None = None) -> Artifact:
        """Write the network as an ``mlp`` artifact at ``path`` (``<name>.brdfx``; name: the folder's stem),
        validated on write, with the training measurement's provenance; ``metrics`` default to
        :meth:`loss_metrics`. Returns the loaded :class:`~brdfx.artifact.document.Artifact`."""
        path = Path(path)
        written = write_artifact(path, name=name or path.stem, kind="mlp", onnx_bytes=self.onnx_bytes(),
                                 signature="in-plane", model=self.model_dict(),
                                 metrics=self.loss_metrics() if metrics is None else metrics,
                                 provenance=self.provenance)
        return load_artifact(written)


def _check_float32_range(measurement: Measurement, train: Measurement) -> None:
    """The network (f = s exp(z), s the mean training value) and its ONNX graph are float32: refuse data
    it cannot hold rather than train on values cast to inf or 0."""
    f32 = np.finfo(np.float32)
    low, high = float(f32.tiny) * 1e3, float(f32.max) / 10
    peak, mean = float(train.values.max()), float(train.values.mean())
    if peak == 0.0:
        raise InputError(f"measurement {measurement.name!r}: every training value is 0; there is nothing to learn")
    if peak > high or mean < low:
        raise InputError(f"measurement {measurement.name!r}: training values (mean {mean:.3g}, max {peak:.3g} "
                         f"1/sr) are outside what the float32 network holds (about {low:.0e} to {high:.0e} 1/sr)")


def _tensors(measurement: Measurement, config: TrainingConfig):
    """Normalised inputs x [N, 3], targets f [N, 1] and Eq. 6 weights [N, 1], float32."""
    import torch

    ti, tr, lam, f = flatten_samples(measurement)
    as32 = lambda a: torch.as_tensor(np.asarray(a, np.float32))  # noqa: E731
    x = _network_class().normalise(as32(ti), as32(tr), as32(lam))
    return x, as32(f)[:, None], as32(eq6_weights(ti, tr, config.gamma, config.gamma_unit))[:, None]


class _Deterministic:
    """Single-threaded, deterministic torch for the duration of a ``with`` block (restored after)."""

    def __enter__(self):
        import torch

        self._threads = torch.get_num_threads()
        self._det = (torch.are_deterministic_algorithms_enabled(), torch.is_deterministic_algorithms_warn_only_enabled())
        torch.set_num_threads(1)
        # torch.use_deterministic_algorithms(True) minus its import of torch._inductor (~1 s; it only sets the
        # compiler's flag, and nothing here is compiled)
        torch._C._set_deterministic_algorithms(True, warn_only=False)
        return self

    def __exit__(self, *exc):
        import torch

        torch.set_num_threads(self._threads)
        torch._C._set_deterministic_algorithms(self._det[0], warn_only=self._det[1])
        return False


class _FusedAdam:
    """Adam as ``torch.optim.Adam(params, lr, fused=True)`` computes it (betas 0.9, 0.999, eps 1e-8), by the
    same fused kernel, so the weights are bit-identical (tested), without ``torch.optim``, whose first use
    imports ``torch._dynamo`` (about 1 s, a third of a ``brdfx train``)."""

    def __init__(self, params: list, lr: float):
        import torch

        self.params, self.lr = params, lr
        self.exp_avgs = [torch.zeros_like(p, memory_format=torch.preserve_format) for p in params]
        self.exp_avg_sqs = [torch.zeros_like(p, memory_format=torch.preserve_format) for p in params]
        self.steps = [torch.zeros((), dtype=torch.float32) for _ in params]

    def zero_grad(self) -> None:
        for p in self.params:
            p.grad = None

    def step(self) -> None:
        import torch

        with torch.no_grad():
            torch._foreach_add_(self.steps, 1)
            torch._fused_adam_(self.params, [p.grad for p in self.params], self.exp_avgs, self.exp_avg_sqs, [],
                               self.steps, amsgrad=False, lr=self.lr, beta1=0.9, beta2=0.999, weight_decay=0.0,
                               eps=1e-8, maximize=False, grad_scale=None, found_inf=None)


def train_mlp(measurement: Measurement, config: TrainingConfig = TrainingConfig(), *,
              split: Split | None = None,
              on_epoch: Callable[[dict], None] | None = None) -> MLPResult:
    """Train the Section 4.2 network on ``split.train`` (Table 2 split by default), keeping the weights
    with the lowest Eq. 6 loss on ``split.test``. ``on_epoch`` receives each epoch's record."""
    import time

    import torch

    require_spectral(measurement)
    split = split or table2_split(measurement)
    train, test = split.train, split.test
    if len(train) < 2:
        raise InputError(f"measurement {measurement.name!r}: {len(train)} training sample(s), too few to train")
    if test.wavelengths_nm is None or not np.array_equal(test.wavelengths_nm, train.wavelengths_nm):
        raise InputError(f"measurement {measurement.name!r}: training and test parts have different wavelengths")
    _check_float32_range(measurement, train)
    started = time.perf_counter()
    with _Deterministic():
        x, y, w = _tensors(train, config)
        x_test, y_test, w_test = _tensors(test, config)
        net = build_network(float(train.values.mean()) or 1.0, config.seed)
        opt = _FusedAdam(list(net.parameters()), config.learning_rate)
        gen = torch.Generator().manual_seed(config.seed)
        n = len(y)
        history: list[dict] = []
        best_state, best_loss, best_epoch = None, np.inf, 0
        for epoch in range(1, config.epochs + 1):
            net.train()
            lr = opt.lr
            perm = torch.randperm(n, generator=gen)
            xs, ys, ws = x[perm], y[perm], w[perm]
            for k in range(0, n, config.batch_size):
                end = k + config.batch_size
                opt.zero_grad()
                eq6_loss(net.head(xs[k:end]), ys[k:end], ws[k:end]).backward()
                opt.step()
            opt.lr *= config.lr_decay  # torch.optim.lr_scheduler.ExponentialLR's update
            net.eval()
            with torch.no_grad():
                train_loss = float(eq6_loss(net.head(x), y, w))
                test_loss = float(eq6_loss(net.head(x_test), y_test, w_test))
            if not (np.isfinite(train_loss) and np.isfinite(test_loss)):
                raise InputError(f"measurement {measurement.name!r}: training diverged at epoch {epoch} "
                                 f"(non-finite loss)")
            record = {"epoch": epoch, "lr": lr, "train_loss": train_loss, "test_loss": test_loss}
            history.append(record)
            if test_loss < best_loss:
                best_loss, best_epoch = test_loss, epoch
                best_state = {k: v.clone() for k, v in net.state_dict().items()}
            if on_epoch is not None:
                on_epoch(record)
        net.load_state_dict(best_state)
        net.eval()
    return MLPResult(
        measurement=measurement.name, provenance=measurement.provenance, network=net, config=config, history=history, best_epoch=best_epoch,
        train_angles=split.train_angles, test_angles=split.test_angles,
        wavelengths_nm=train.wavelengths_nm.copy(),
        n_train_samples=n, n_test_samples=len(y_test), seconds=time.perf_counter() - started)


def export_onnx(network) -> bytes:
    """ONNX bytes of ``network`` with the in-plane signature: inputs ``theta_i_deg``, ``theta_r_deg``,
    ``wavelength_nm`` float32 [N] (dynamic N), output ``f`` float32 [N, 1]; normalisation and exp
    inside the graph (:func:`brdfx.artifact.onnx_mlp.build_mlp_graph`)."""
    import onnx

    from brdfx.artifact.onnx_mlp import build_mlp_graph

    linear = [m for m in network.layers if hasattr(m, "weight")]
    layers = [(m.weight.detach().numpy(), m.bias.detach().numpy()) for m in linear]
    model = build_mlp_graph(layers, float(network.output_scale), inputs=INPUT_NAMES, output=OUTPUT_NAME,
                            offset=(0.0, 0.0, WAVELENGTH_CENTER_NM),
                            scale=(ANGLE_SCALE_DEG, ANGLE_SCALE_DEG, WAVELENGTH_SCALE_NM))
    buf = io.BytesIO()
    onnx.save_model(model, buf)
    return buf.getvalue()
