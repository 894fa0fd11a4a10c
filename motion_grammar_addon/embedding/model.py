"""Stacked autoencoder and the two heads (thesis 4.3-4.4), in torch on the CPU.

Layer sizes (documented in docs/embedding.md): input D (189 for SNU) -> 256 -> 128 -> 32 ->
code (2 by default), tanh hidden units, linear code. Each layer is first trained as its own
autoencoder on the previous layer's codes (greedy layer-wise), then the stack is fine-tuned
end to end on reconstruction. The heads see the frozen features of a 5-frame window: the
activations of the two deepest hidden layers (128 and 32 units) and the code of each frame
(162 values per frame with a 2-unit code).
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np

from .torch_support import import_torch

log = logging.getLogger(__name__)
HIDDEN = (256, 128, 32)
FEATURE_LAYERS = 4      # the heads see every encoder layer's output (256+128+32+code)

Progress = Callable[[str, float], None]


class Cancelled(Exception):
    """Training was cancelled by the caller's token."""


@dataclass
class TrainConfig:
    epochs: int = 12
    batch: int = 256
    lr: float = 1e-3
    seed: int = 0
    threads: int = 1
    code_size: int = 2
    max_seconds: float | None = None
    progress: Progress | None = None
    cancelled: Callable[[], bool] = field(default=lambda: False)


def _layers(torch: Any, sizes: list[int]) -> tuple[Any, Any]:
    nn = torch.nn
    enc, dec = [], []
    for k in range(len(sizes) - 1):
        last = k == len(sizes) - 2
        enc.append(nn.Sequential(nn.Linear(sizes[k], sizes[k + 1]),
                                 nn.Identity() if last else nn.Tanh()))
        dec.append(nn.Sequential(nn.Linear(sizes[k + 1], sizes[k]),
                                 nn.Identity() if k == 0 else nn.Tanh()))
    return nn.ModuleList(enc), nn.ModuleList(dec)


def head_config(cfg: TrainConfig, progress: Progress | None = None) -> TrainConfig:
    """The heads train on far fewer frames than the autoencoder: three times the epochs."""
    return TrainConfig(**{**cfg.__dict__, "progress": progress,
                          "epochs": max(cfg.epochs * 3, 6)})


def build_autoencoder(input_size: int, code_size: int) -> Any:
    torch = import_torch(threads=None)

    class StackedAutoencoder(torch.nn.Module):
        def __init__(self) -> None:
            super().__init__()
            self.sizes = [input_size, *HIDDEN, code_size]
            self.encoders, self.decoders = _layers(torch, self.sizes)

        def encode(self, x, depth: int | None = None):
            for layer in self.encoders[:depth]:
                x = layer(x)
            return x

        def decode(self, z, depth: int | None = None):
            start = len(self.decoders) if depth is None else depth
            for layer in reversed(self.decoders[:start]):
                z = layer(z)
            return z

        def forward(self, x):
            return self.decode(self.encode(x))

        def features(self, x):
            """Frozen per-frame features for the heads: the two deepest hidden layers and
            the code."""
            outputs = []
            for layer in self.encoders:
                x = layer(x)
                outputs.append(x)
            return torch.cat(outputs[-FEATURE_LAYERS:], dim=1)

    return StackedAutoencoder()


def _batches(torch: Any, n: int, batch: int, gen: Any):
    order = torch.randperm(n, generator=gen)
    for k in range(0, n, batch):
        yield order[k:k + batch]


def _fit(torch: Any, params, loss_fn: Callable, n: int, cfg: TrainConfig, stage: str,
         gen: Any, share: tuple[float, float], started: float) -> float:
    opt = torch.optim.Adam(params, lr=cfg.lr)
    loss_value = float("nan")
    for epoch in range(cfg.epochs):
        total, count = 0.0, 0
        for idx in _batches(torch, n, cfg.batch, gen):
            if cfg.cancelled():
                raise Cancelled(stage)
            opt.zero_grad()
            loss = loss_fn(idx)
            loss.backward()
            opt.step()
            total += loss.item() * len(idx)
            count += len(idx)
        loss_value = total / max(count, 1)
        if cfg.progress:
            done = share[0] + share[1] * (epoch + 1) / cfg.epochs
            cfg.progress(f"{stage}: epoch {epoch + 1}/{cfg.epochs} loss {loss_value:.4f}", done)
        if cfg.max_seconds and time.perf_counter() - started > cfg.max_seconds:
            log.info("%s stopped after %d epochs at the time limit", stage, epoch + 1)
            break
    return loss_value


def train_autoencoder(x: np.ndarray, cfg: TrainConfig) -> Any:
    """Greedy layer-wise training, then end-to-end fine-tuning; ``x`` is standardised."""
    torch = import_torch(cfg.threads)
    torch.manual_seed(cfg.seed)
    gen = torch.Generator().manual_seed(cfg.seed)
    model = build_autoencoder(x.shape[1], cfg.code_size)
    data = torch.from_numpy(np.ascontiguousarray(x, dtype=np.float32))
    n = len(data)
    stages = len(model.encoders) + 1
    started = time.perf_counter()
    mse = torch.nn.functional.mse_loss
    for k in range(len(model.encoders)):
        with torch.no_grad():
            inputs = model.encode(data, k)
        enc, dec = model.encoders[k], model.decoders[k]
        _fit(torch, [*enc.parameters(), *dec.parameters()],
             lambda idx: mse(dec(enc(inputs[idx])), inputs[idx]), n, cfg,
             f"layer {k + 1}", gen, (k / stages, 1 / stages), started)
    _fit(torch, model.parameters(), lambda idx: mse(model(data[idx]), data[idx]), n, cfg,
         "fine-tune", gen, ((stages - 1) / stages, 1 / stages), started)
    model.eval()
    return model


def feature_size(sizes: list[int]) -> int:
    """Values per frame that ``features`` returns for an autoencoder of these sizes."""
    return sum(sizes[-FEATURE_LAYERS:])


def build_head(input_size: int, outputs: int) -> Any:
    torch = import_torch(threads=None)
    nn = torch.nn
    return nn.Sequential(nn.Linear(input_size, 128), nn.Tanh(), nn.Linear(128, outputs))


def train_heads(features: np.ndarray, labels: np.ndarray, phase: np.ndarray, classes: int,
                cfg: TrainConfig) -> tuple[Any, Any]:
    """Segmentation (regress sin(pi i/N) through a sigmoid) and classification (softmax)
    heads on frozen window features of the labelled frames."""
    torch = import_torch(cfg.threads)
    torch.manual_seed(cfg.seed + 1)
    gen = torch.Generator().manual_seed(cfg.seed + 1)
    mask = labels >= 0
    x = torch.from_numpy(np.ascontiguousarray(features[mask], dtype=np.float32))
    y = torch.from_numpy(labels[mask].astype(np.int64))
    p = torch.from_numpy(phase[mask].astype(np.float32))
    seg = build_head(x.shape[1], 1)
    cls = build_head(x.shape[1], classes)
    started = time.perf_counter()
    _fit(torch, seg.parameters(),
         lambda idx: torch.nn.functional.mse_loss(torch.sigmoid(seg(x[idx]))[:, 0], p[idx]),
         len(x), cfg, "segmentation", gen, (0.0, 0.5), started)
    _fit(torch, cls.parameters(),
         lambda idx: torch.nn.functional.cross_entropy(cls(x[idx]), y[idx]),
         len(x), cfg, "classification", gen, (0.5, 0.5), started)
    seg.eval()
    cls.eval()
    return seg, cls
