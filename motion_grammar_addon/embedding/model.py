"""Stacked autoencoder and the heads (thesis 4.3-4.4), trained in torch on the CPU.

Layer sizes (documented in docs/embedding.md): input D (189 for SNU) -> 256 -> 128 -> 32 ->
code (2 by default), tanh hidden units, linear code. Each layer is first trained as its own
autoencoder on the previous layer's codes (greedy layer-wise), then the stack is fine-tuned
end to end on reconstruction. The heads see the frozen features of a 5-frame window: the
outputs of every encoder layer (256 + 128 + 32 + code values per frame). Two kinds of heads:
the thesis' 5-frame window MLPs (``build_head``, kept as the evaluation baseline) and the
temporal head (``TemporalHead``): dilated convolutions over the whole feature sequence, about
two seconds of context, giving terminal and boundary logits per frame. Inference runs in
numpy (``numpy_nets``) from the arrays ``state_arrays`` exports.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np

from ..cancel import CancelToken
from ..progress import Progress, ProgressFn
from .torch_support import import_torch

log = logging.getLogger(__name__)
HIDDEN = (256, 128, 32)
FEATURE_LAYERS = 4      # the heads see every encoder layer's output (256+128+32+code)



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
    frame_stride: int = 1          # autoencoder: every n-th frame (30 fps frames are close)
    progress: ProgressFn | None = None
    cancel: CancelToken = field(default_factory=CancelToken)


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


def head_config(cfg: TrainConfig, progress: ProgressFn | None = None) -> TrainConfig:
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
            if cfg.cancel.cancelled:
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
            cfg.progress(Progress(f"{stage}: epoch {epoch + 1}/{cfg.epochs} loss "
                                  f"{loss_value:.4f}", done, stage,
                                  {"epoch": epoch + 1, "epochs": cfg.epochs,
                                   "loss": loss_value}))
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
    data = torch.from_numpy(np.ascontiguousarray(x[::max(1, cfg.frame_stride)],
                                                 dtype=np.float32))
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


# ---------------------------------------------------------------------- temporal head
@dataclass
class HeadConfig:
    """The temporal head and its training (chosen on validation folds, docs/embedding.md)."""

    channels: int = 48
    dilations: tuple[int, ...] = (1, 2, 4, 8, 16)     # 3 taps each: 63 frames, 2.1 s
    dropout: float = 0.3
    input_dropout: float = 0.2
    lr: float = 3e-3
    weight_decay: float = 1e-4
    epochs: int = 25
    steps: int = 30                # batches per epoch
    patience: int = 5              # early stopping on the validation takes
    min_epochs: int = 6            # ... not before this many epochs
    label_smoothing: float = 0.0
    recurrent: bool = False        # a bidirectional GRU over the whole take after the convs
    self_training: int = 0         # rounds of pseudo-labelling the unlabelled frames
    pseudo_confidence: float = 0.8
    pseudo_share: float = 0.3
    balance_power: float = 0.5     # class weight 1 / frequency ** power
    chunk: int = 128               # frames per training crop (about 4 s)
    batch: int = 16
    balance: bool = True           # class weights (1 / sqrt frequency)
    mirror: bool = True            # augmentation: left/right mirrored copies
    speed_changes: bool = True     # augmentation: copies at 0.8 and 1.25 times the speed
    boundary_sigma: float = 1.5
    seed: int = 0
    threads: int = 1
    progress: ProgressFn | None = None
    cancel: CancelToken = field(default_factory=CancelToken)


@dataclass
class Sequence:
    """One take (or an augmented copy) as the temporal head sees it."""

    features: np.ndarray          # (F, D) float32 autoencoder features
    labels: np.ndarray            # (F,) terminal index, -1 unlabelled
    clips: list[tuple[int, int, str]]
    weight: float = 1.0           # crops drawn per labelled frame, against real takes' 1


def boundary_target(n: int, clips: list[tuple[int, int, str]], sigma: float) -> np.ndarray:
    """Soft per-frame target: 1 at a clip's first and last frame, Gaussian around them."""
    target = np.zeros(n, dtype=np.float32)
    if not clips or sigma <= 0:
        return target
    marks = np.array(sorted({x for a, b, _ in clips for x in (a, b)}), dtype=float)
    dist = np.abs(np.arange(n)[:, None] - marks[None, :]).min(axis=1)
    return np.exp(-0.5 * (dist / sigma) ** 2).astype(np.float32)


def build_temporal_head(input_size: int, classes: int, cfg: HeadConfig) -> Any:
    torch = import_torch(threads=None)
    nn = torch.nn

    class TemporalHead(nn.Module):
        def __init__(self) -> None:
            super().__init__()
            self.dilations = list(cfg.dilations)
            self.inp = nn.Linear(input_size, cfg.channels)
            self.blocks = nn.ModuleList(
                nn.Conv1d(cfg.channels, cfg.channels, 3, dilation=d, padding=d,
                          padding_mode="replicate") for d in self.dilations)
            self.out = nn.Linear(cfg.channels, classes + 1)
            self.drop_in = nn.Dropout(cfg.input_dropout)
            self.drop = nn.Dropout(cfg.dropout)
            self.gru = (nn.GRU(cfg.channels, cfg.channels // 2, batch_first=True,
                               bidirectional=True) if cfg.recurrent else None)

        def forward(self, x):                     # (B, T, D) -> (B, T, K + 1)
            h = torch.relu(self.inp(self.drop_in(x))).transpose(1, 2)
            for conv in self.blocks:
                h = h + torch.relu(conv(self.drop(h)))
            h = h.transpose(1, 2)
            if self.gru is not None:
                h = h + self.gru(self.drop(h))[0]
            return self.out(self.drop(h))

    return TemporalHead()


def _crop(seq: Sequence, target: np.ndarray, centre: int, length: int):
    """A ``length``-frame crop around ``centre`` (edges repeat; padding gets no loss)."""
    n = len(seq.labels)
    start = centre - length // 2
    frames = np.arange(start, start + length)
    idx = np.clip(frames, 0, n - 1)
    labels = seq.labels[idx].copy()
    labels[(frames < 0) | (frames >= n)] = -1
    return seq.features[idx], labels, target[idx]


def class_weights(labels: np.ndarray, classes: int, power: float = 0.5) -> np.ndarray:
    counts = np.bincount(labels[labels >= 0], minlength=classes).astype(float)
    w = 1.0 / np.maximum(counts, 1.0) ** power
    w *= counts.sum() / max((w * counts).sum(), 1e-9)          # mean weight per frame 1
    return w.astype(np.float32)


def head_logits(torch: Any, head: Any, features: np.ndarray) -> np.ndarray:
    with torch.no_grad():
        return head(torch.from_numpy(features[None]))[0].numpy()


def train_temporal_head(versions: list[list[Sequence]], val: list[Sequence], classes: int,
                        cfg: HeadConfig, refit: list[list[Sequence]] | None = None,
                        ) -> tuple[Any, dict]:
    """Train on crops of the takes (each take's augmented copies in ``versions[i]``, the
    original first): each crop is centred on a labelled frame drawn at random from one copy
    at random; ``cfg.steps`` batches per epoch; early stopping on frame accuracy of the
    validation takes ``val`` (not before ``cfg.min_epochs``; the best epoch is kept). With
    ``refit`` (the validation takes' own copies) a fresh head is then trained on everything
    for the best epoch count, so the validation takes are not lost to training."""
    started = time.perf_counter()
    head, history, best_epoch, best_acc = _train_head(versions, val, classes, cfg, cfg.epochs)
    info = {"best_epoch": best_epoch, "val_accuracy": round(best_acc, 4),
            "epochs_run": len(history), "history": [round(h["val_accuracy"], 4)
                                                    for h in history]}
    if refit and val:
        head, _, _, _ = _train_head(versions + refit, [], classes, cfg, best_epoch)
        info["refit_epochs"] = best_epoch
    info["seconds"] = round(time.perf_counter() - started, 1)
    return head, info


def _train_head(versions: list[list[Sequence]], val: list[Sequence], classes: int,
                cfg: HeadConfig, epochs: int) -> tuple[Any, list[dict], int, float]:
    """One training run: (head with the best validation weights, or the last ones without
    validation takes; history; best epoch; its validation accuracy)."""
    torch = import_torch(cfg.threads)
    torch.manual_seed(cfg.seed)
    rng = np.random.default_rng(cfg.seed)
    originals = [v[0] for v in versions]
    pool = [s for v in versions for s in v]
    labelled = [np.flatnonzero(s.labels >= 0) for s in pool]
    weight = np.array([len(x) * s.weight for x, s in zip(labelled, pool)], dtype=float)
    targets = [boundary_target(len(s.labels), s.clips, cfg.boundary_sigma) for s in pool]
    d = originals[0].features.shape[1]
    head = build_temporal_head(d, classes, cfg)
    weights = torch.from_numpy(class_weights(np.concatenate([s.labels for s in originals]),
                                             classes, cfg.balance_power) if cfg.balance
                               else np.ones(classes, dtype=np.float32))
    opt = torch.optim.AdamW(head.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
    ce = torch.nn.CrossEntropyLoss(weight=weights, ignore_index=-1,
                                   label_smoothing=cfg.label_smoothing)
    bce = torch.nn.functional.binary_cross_entropy_with_logits
    best = (-float("inf"), None, 0)
    history = []
    stale = 0
    for epoch in range(epochs):
        head.train()
        total = 0.0
        for _step in range(cfg.steps):
            if cfg.cancel.cancelled:
                raise Cancelled("temporal head")
            seqs = rng.choice(len(pool), size=cfg.batch, p=weight / weight.sum())
            parts = [_crop(pool[j], targets[j], int(rng.choice(labelled[j])), cfg.chunk)
                     for j in seqs]
            x = torch.from_numpy(np.stack([p[0] for p in parts]))
            y = torch.from_numpy(np.stack([p[1] for p in parts]).astype(np.int64))
            b = torch.from_numpy(np.stack([p[2] for p in parts]))
            out = head(x)
            mask = y >= 0
            loss = ce(out[..., :classes].reshape(-1, classes), y.reshape(-1))
            loss = loss + bce(out[..., classes][mask], b[mask])
            opt.zero_grad()
            loss.backward()
            opt.step()
            total += float(loss.detach())
        head.eval()
        correct = count = 0
        for s in val:
            mask = s.labels >= 0
            pred = head_logits(torch, head, s.features)[:, :classes].argmax(axis=1)
            correct += int((pred[mask] == s.labels[mask]).sum())
            count += int(mask.sum())
        acc = correct / max(count, 1) if val else float(epoch)   # no validation: the last
        history.append({"epoch": epoch + 1, "loss": round(total, 4), "val_accuracy": acc})
        if cfg.progress:
            cfg.progress(Progress(f"temporal head: epoch {epoch + 1}/{epochs} "
                                  + (f"validation accuracy {acc:.3f}" if val else
                                     f"loss {total / cfg.steps:.3f}"),
                                  (epoch + 1) / epochs, "temporal head",
                                  {"epoch": epoch + 1, "epochs": epochs,
                                   "val_accuracy": acc if val else float("nan")}))
        if acc > best[0]:
            best = (acc, {k: v.clone() for k, v in head.state_dict().items()}, epoch + 1)
            stale = 0
        else:
            stale += 1
            if stale >= cfg.patience and epoch + 1 >= cfg.min_epochs:
                break
    head.load_state_dict(best[1])
    head.eval()
    return head, history, best[2], (best[0] if val else float("nan"))


def state_arrays(module: Any, prefix: str) -> dict[str, np.ndarray]:
    """A module's weights as float32 arrays keyed ``<prefix>.<state key>`` (``ae`` for the
    autoencoder, ``head`` for the temporal head), as the model file stores them."""
    return {f"{prefix}.{k}": v.detach().cpu().numpy().astype(np.float32)
            for k, v in module.state_dict().items()}


def modules_from_arrays(arrays: dict[str, np.ndarray], dilations: list[int],
                        classes: int) -> tuple[Any, Any]:
    """The torch autoencoder and temporal head holding ``arrays`` (the reference that the
    numpy inference is tested against)."""
    torch = import_torch(threads=None)
    ae_state = {k[3:]: torch.from_numpy(v) for k, v in arrays.items() if k.startswith("ae.")}
    head_state = {k[5:]: torch.from_numpy(v) for k, v in arrays.items()
                  if k.startswith("head.")}
    n_layers = sum(1 for k in ae_state if k.startswith("encoders.") and k.endswith(".0.weight"))
    input_size = ae_state["encoders.0.0.weight"].shape[1]
    code = ae_state[f"encoders.{n_layers - 1}.0.weight"].shape[0]
    ae = build_autoencoder(int(input_size), int(code))
    ae.load_state_dict(ae_state)
    cfg = HeadConfig(channels=int(head_state["inp.weight"].shape[0]),
                     dilations=tuple(dilations), recurrent="gru.weight_ih_l0" in head_state)
    head = build_temporal_head(int(head_state["inp.weight"].shape[1]), classes, cfg)
    head.load_state_dict(head_state)
    return ae.eval(), head.eval()
