"""Training loop for :class:`~ndfield.model.learn.network.TwoBranchDense`.

Liu's schedule (2019, §5.5): Adam at 1e-3, learning rate halved when the
validation loss stops improving, a mini-batch that starts large and halves
over time ("growing precision"), early stopping on a validation split of whole
captures, best weights kept.  Presets trade speed for accuracy; a wall-clock
budget stops training early and keeps the best weights so far.  Training is
deterministic for a seed on one device, and resumes from its checkpoint.
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import torch
from numpy.typing import NDArray

from ndfield.io.atomic import atomic_path
from ndfield.model.learn.dataset import FeatureTable
from ndfield.model.learn.losses import mse_plus_rer
from ndfield.model.learn.network import NetworkShape, TwoBranchDense

__all__ = [
    "Preset",
    "PRESETS",
    "PRECISIONS",
    "TrainingLog",
    "train_network",
    "choose_device",
    "predict_table",
]


@dataclasses.dataclass(frozen=True)
class Preset:
    """How much network and how much training.

    Attributes
    ----------
    shape : NetworkShape
        Widths and depth (``paper`` is Liu's architecture).
    max_epochs : int
        Upper bound on epochs.
    pixels_per_epoch : int
        (hour, pixel) samples drawn per epoch.
    batch_start, batch_min : int
        Mini-batch size [pixels] at the start and the smallest it halves to.
    halve_every : int
        Epochs between halvings of the mini-batch.
    patience : int
        Epochs without validation improvement before stopping.
    """

    shape: NetworkShape
    max_epochs: int
    pixels_per_epoch: int
    batch_start: int
    batch_min: int
    halve_every: int
    patience: int
    learning_rate: float = 1e-3


PRESETS: dict[str, Preset] = {
    "fast": Preset(NetworkShape(128, 3, 64, 128), 40, 400_000, 8192, 2048, 12, 8),
    "balanced": Preset(NetworkShape(256, 4, 128, 256), 60, 800_000, 8192, 1024, 15, 10),
    "paper": Preset(NetworkShape(600, 4, 400, 600), 90, 1_500_000, 6 * 8192, 8192, 30, 12),
}


@dataclasses.dataclass
class TrainingLog:
    """What happened: per-epoch losses and why training stopped."""

    train_loss: list[float] = dataclasses.field(default_factory=list)
    val_loss: list[float] = dataclasses.field(default_factory=list)
    learning_rate: list[float] = dataclasses.field(default_factory=list)
    batch_size: list[int] = dataclasses.field(default_factory=list)
    best_epoch: int = -1
    stopped_because: str = ""
    seconds: float = 0.0


def choose_device(prefer: str | None = None) -> torch.device:
    """CUDA when present (or as asked), else CPU."""
    if prefer:
        return torch.device(prefer)
    return torch.device("cuda" if torch.cuda.is_available() else "cpu")


def _to_tensors(table: FeatureTable, device: torch.device) -> dict[str, torch.Tensor]:
    tensors = {
        "px": table.px,
        "py": table.py,
        "avg": table.avg,
        "hour": table.hour,
        "skymap": table.skymap,
        "sunpatch": table.sunpatch,
        "weight": table.weight,
    }
    if table.target is not None:
        tensors["target"] = table.target
    if table.learn is not None:
        tensors["learn"] = table.learn
    return {key: torch.from_numpy(np.ascontiguousarray(v)).to(device) for key, v in tensors.items()}


def _batch(t: dict[str, torch.Tensor], hours: torch.Tensor, pixels: torch.Tensor):
    room = torch.stack(
        [
            t["px"][pixels],
            t["py"][pixels],
            *t["hour"][hours].unbind(1),
            t["avg"][pixels],
            t["skymap"][hours, pixels],
        ],
        dim=1,
    )
    return room, t["sunpatch"][hours, pixels].unsqueeze(1)


#: Arithmetic of prediction: ``float32`` (the default) or ``bfloat16`` matrix
#: products (weights and activations rounded to 8 significant bits, sums kept in
#: float32), 2-3x faster on CPUs with AMX or AVX-512 BF16 and on recent GPUs, slower
#: elsewhere; benchmarks/model.py measures what it costs in accuracy.
PRECISIONS: tuple[str, ...] = ("float32", "bfloat16")

#: Rows per forward pass when predicting.  Activations of ~8k rows stay in the
#: CPU caches; passes of 128k rows ran 2-3x slower on a 2-core machine
#: (benchmarks/model.py, "predict year").
ROWS_PER_PASS = 8192


def _forward_in_passes(net: TwoBranchDense, room: torch.Tensor, sun: torch.Tensor) -> torch.Tensor:
    """``net(room, sun)`` evaluated :data:`ROWS_PER_PASS` rows at a time."""
    if room.shape[0] <= ROWS_PER_PASS:
        return net(room, sun)
    return torch.cat(
        [
            net(room[start : start + ROWS_PER_PASS], sun[start : start + ROWS_PER_PASS])
            for start in range(0, room.shape[0], ROWS_PER_PASS)
        ]
    )


def _evaluate(net: TwoBranchDense, t: dict[str, torch.Tensor], chunk: int = ROWS_PER_PASS) -> float:
    """Validation loss over every (hour, pixel) of a table."""
    n_hours, n_pixels = t["skymap"].shape
    hours = torch.arange(n_hours, device=t["px"].device).repeat_interleave(n_pixels)
    pixels = torch.arange(n_pixels, device=t["px"].device).repeat(n_hours)
    preds = []
    net.eval()
    with torch.no_grad():
        for start in range(0, hours.numel(), chunk):
            h, p = hours[start : start + chunk], pixels[start : start + chunk]
            room, sun = _batch(t, h, p)
            preds.append(net(room, sun))
    net.train()
    pred = torch.cat(preds)
    target = t["target"][hours, pixels]
    weight = t["weight"][pixels]
    if "learn" in t:
        weight = weight * t["learn"][hours, pixels]
    return float(mse_plus_rer(pred, target, weight).item())


def train_network(
    train_table: FeatureTable,
    val_table: FeatureTable,
    preset: Preset,
    *,
    use_sun_branch: bool = True,
    budget_s: float | None = None,
    seed: int = 0,
    device: torch.device | None = None,
    checkpoint_path: Path | None = None,
    on_epoch: Callable[[int, float, float, float], None] | None = None,
) -> tuple[TwoBranchDense, TrainingLog]:
    """Train a network on a training table, keeping the best validation weights.

    Parameters
    ----------
    train_table, val_table : FeatureTable
        Training and validation (hour, pixel) features with targets; the
        validation hours are whole captures held out from training.
    preset : Preset
        Network size and schedule.
    use_sun_branch : bool
        False drops the sun-patch branch (the crude model never admits sun).
    budget_s : float, optional
        Wall-clock budget [s]; training stops after the epoch that exceeds it.
    checkpoint_path : Path, optional
        Checkpoint written (atomically) after every epoch; if it exists,
        training resumes from it.
    on_epoch : callable, optional
        ``on_epoch(epoch, train_loss, val_loss, eta_s)`` progress callback.
    """
    if train_table.target is None or val_table.target is None:
        raise ValueError("training and validation tables need targets")
    device = device or choose_device()
    torch.manual_seed(seed)
    rng = np.random.default_rng(seed)
    shape = dataclasses.replace(preset.shape, room_inputs=4 + train_table.hour.shape[1])
    if not use_sun_branch:
        shape = dataclasses.replace(shape, sun_width=0)
    net = TwoBranchDense(shape).to(device)
    optimizer = torch.optim.Adam(net.parameters(), lr=preset.learning_rate)
    scheduler = torch.optim.lr_scheduler.ReduceLROnPlateau(optimizer, factor=0.5, patience=2)
    log = TrainingLog()
    best_state = {k: v.detach().clone() for k, v in net.state_dict().items()}
    best_val = math.inf
    start_epoch = 0
    if checkpoint_path is not None and Path(checkpoint_path).exists():
        saved = torch.load(checkpoint_path, map_location=device, weights_only=False)
        net.load_state_dict(saved["net"])
        optimizer.load_state_dict(saved["optimizer"])
        scheduler.load_state_dict(saved["scheduler"])
        best_state, best_val = saved["best_state"], saved["best_val"]
        log = saved["log"]
        start_epoch = saved["epoch"] + 1
        rng.bit_generator.state = saved["rng"]
        torch.set_rng_state(saved["torch_rng"])
    train_t = _to_tensors(train_table, device)
    val_t = _to_tensors(val_table, device)
    began = time.perf_counter() - log.seconds
    epochs_without_gain = 0 if not log.val_loss else len(log.val_loss) - 1 - log.best_epoch
    for epoch in range(start_epoch, preset.max_epochs):
        batch = max(preset.batch_min, preset.batch_start >> (epoch // preset.halve_every))
        hours, pixels = _epoch_samples(rng, train_table, preset.pixels_per_epoch)
        train_loss = _train_epoch(net, optimizer, train_t, hours, pixels, batch, device)
        val_loss = _evaluate(net, val_t)
        scheduler.step(val_loss)
        log.train_loss.append(train_loss)
        log.val_loss.append(val_loss)
        log.learning_rate.append(optimizer.param_groups[0]["lr"])
        log.batch_size.append(batch)
        if val_loss < best_val:
            best_val, log.best_epoch, epochs_without_gain = val_loss, epoch, 0
            best_state = {k: v.detach().clone() for k, v in net.state_dict().items()}
        else:
            epochs_without_gain += 1
        log.seconds = time.perf_counter() - began
        per_epoch = log.seconds / (epoch + 1)
        if on_epoch is not None:
            on_epoch(
                epoch, log.train_loss[-1], val_loss, per_epoch * (preset.max_epochs - epoch - 1)
            )
        if checkpoint_path is not None:
            _save_checkpoint(
                checkpoint_path, net, optimizer, scheduler, best_state, best_val, log, epoch, rng
            )
        reason = _stop_reason(epochs_without_gain, log.seconds, optimizer, preset, budget_s)
        if reason:
            log.stopped_because = reason
            break
    else:
        log.stopped_because = f"{preset.max_epochs} epochs done"
    net.load_state_dict(best_state)
    net.eval()
    return net, log


def _epoch_samples(
    rng: np.random.Generator, table: FeatureTable, n_samples: int
) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """Random (hour, pixel) pairs of one epoch; samples physics gives are never drawn."""
    n_hours, n_pixels = table.skymap.shape
    hours = rng.integers(0, n_hours, size=n_samples)
    pixels = rng.integers(0, n_pixels, size=n_samples)
    if table.learn is not None:
        keep = table.learn[hours, pixels]
        hours, pixels = hours[keep], pixels[keep]
    return hours, pixels


def _train_epoch(
    net: TwoBranchDense,
    optimizer: torch.optim.Optimizer,
    tensors: dict[str, torch.Tensor],
    hours: NDArray[np.int64],
    pixels: NDArray[np.int64],
    batch: int,
    device: torch.device,
) -> float:
    """One pass of mini-batches over the epoch's samples; return the mean loss."""
    hours_t = torch.from_numpy(hours).to(device)
    pixels_t = torch.from_numpy(pixels).to(device)
    total, count = 0.0, 0
    for begin in range(0, hours.size, batch):
        h, p = hours_t[begin : begin + batch], pixels_t[begin : begin + batch]
        room, sun = _batch(tensors, h, p)
        loss = mse_plus_rer(net(room, sun), tensors["target"][h, p], tensors["weight"][p])
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        optimizer.step()
        total += float(loss.item()) * h.numel()
        count += h.numel()
    return total / count


def _stop_reason(
    epochs_without_gain: int,
    seconds: float,
    optimizer: torch.optim.Optimizer,
    preset: Preset,
    budget_s: float | None,
) -> str:
    """Why training stops after this epoch ("" to go on)."""
    if epochs_without_gain >= preset.patience:
        return f"no validation improvement for {preset.patience} epochs"
    if budget_s is not None and seconds >= budget_s:
        return f"time budget of {budget_s:.0f} s reached"
    if optimizer.param_groups[0]["lr"] < 1e-10:
        return "learning rate below 1e-10"
    return ""


def _save_checkpoint(path, net, optimizer, scheduler, best_state, best_val, log, epoch, rng):
    state = {
        "net": net.state_dict(),
        "optimizer": optimizer.state_dict(),
        "scheduler": scheduler.state_dict(),
        "best_state": best_state,
        "best_val": best_val,
        "log": log,
        "epoch": epoch,
        "rng": rng.bit_generator.state,
        "torch_rng": torch.get_rng_state(),
    }
    with atomic_path(path) as tmp:
        torch.save(state, tmp)


def predict_table(
    net: TwoBranchDense,
    table: FeatureTable,
    device: torch.device | None = None,
    chunk: int = 1 << 16,
    precision: str = "float32",
) -> np.ndarray:
    """Predicted network units (N, P) for every (hour, pixel) of a table.

    ``precision`` is one of :data:`PRECISIONS`.

    Whole hours are predicted together: the per-pixel columns are shared by every
    hour and the per-hour columns by every pixel, so a chunk's input matrix is
    assembled with one concatenation of broadcast views.
    """
    if precision not in PRECISIONS:
        raise ValueError(f"precision must be one of {PRECISIONS}, not {precision!r}")
    device = device or next(net.parameters()).device
    t = _to_tensors(table, device)
    n_hours, n_pixels = table.skymap.shape
    out = np.empty((n_hours, n_pixels), dtype=np.float32)
    hours_per_chunk = max(1, chunk // max(n_pixels, 1))
    pixel_cols = torch.stack([t["px"], t["py"]], dim=1)  # (P, 2)
    net.eval()
    arithmetic = (
        torch.autocast(device.type, dtype=torch.bfloat16)
        if precision == "bfloat16"
        else contextlib.nullcontext()
    )
    with torch.inference_mode(), arithmetic:
        for start in range(0, n_hours, hours_per_chunk):
            stop = min(start + hours_per_chunk, n_hours)
            n = stop - start
            room = torch.cat(
                [
                    pixel_cols.expand(n, n_pixels, 2),
                    t["hour"][start:stop, None, :].expand(n, n_pixels, t["hour"].shape[1]),
                    t["avg"].expand(n, n_pixels)[..., None],
                    t["skymap"][start:stop, :, None],
                ],
                dim=2,
            ).reshape(n * n_pixels, -1)
            sun = t["sunpatch"][start:stop].reshape(-1, 1)
            pred = _forward_in_passes(net, room, sun)
            out[start:stop] = pred.float().cpu().numpy().reshape(n, n_pixels)
    return out
