"""A trained embedding: normalisation, skeleton, terminals and the three networks, in one file.

Saved with ``torch.save`` as a dict of plain tensors and JSON-able metadata (format
``motion-grammar/embedding@1``), beside the library it was trained for. Loading refuses a
model made for another skeleton or another format version with a clear message.
"""

from __future__ import annotations

import json
import logging
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import LibraryError
from ..motion import Motion, Skeleton
from .frames import WINDOW, pose_features, skeleton_signature, stack_windows
from .model import build_autoencoder, build_head, feature_size
from .torch_support import import_torch

log = logging.getLogger(__name__)
FORMAT = "motion-grammar/embedding@1"


def default_model_path() -> Path:
    """The model shipped with the extension, trained on the SNU basketball data."""
    return Path(__file__).resolve().parents[1] / "data" / "embedding" / "snu_basketball.mgemb"


@dataclass
class EmbeddingModel:
    skeleton_signature: str
    joint_names: list[str]
    terminals: list[str]
    mean: np.ndarray
    std: np.ndarray
    autoencoder: Any
    segmenter: Any
    classifier: Any
    info: dict = field(default_factory=dict)

    @property
    def code_size(self) -> int:
        return self.autoencoder.sizes[-1]

    def check_skeleton(self, skeleton: Skeleton, where: str = "") -> None:
        if skeleton_signature(skeleton) != self.skeleton_signature:
            raise LibraryError(
                f"the embedding model was trained for another skeleton "
                f"({len(self.joint_names)} joints starting {self.joint_names[:3]}), this "
                f"motion has {skeleton.num_joints} joints starting {skeleton.names[:3]}",
                where=where, hint="train a model on this skeleton with 'embed train'")

    def standardise(self, frames: np.ndarray) -> np.ndarray:
        return ((frames - self.mean) / self.std).astype(np.float32)

    # ------------------------------------------------------------------ inference
    def encode(self, frames: np.ndarray) -> np.ndarray:
        """(F, code) codes of raw pose features."""
        torch = import_torch(threads=None)
        with torch.no_grad():
            return self.autoencoder.encode(torch.from_numpy(self.standardise(frames))).numpy()

    def reconstruct(self, frames: np.ndarray) -> np.ndarray:
        """Reconstruction in standardised units (the table 4.1 error measure)."""
        torch = import_torch(threads=None)
        with torch.no_grad():
            return self.autoencoder(torch.from_numpy(self.standardise(frames))).numpy()

    def window_features(self, frames: np.ndarray) -> np.ndarray:
        torch = import_torch(threads=None)
        with torch.no_grad():
            feats = self.autoencoder.features(torch.from_numpy(self.standardise(frames)))
        return stack_windows(feats.numpy(), WINDOW)

    def predict(self, frames: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Per frame: segmentation output in [0, 1] and class probabilities (F, K)."""
        torch = import_torch(threads=None)
        x = torch.from_numpy(self.window_features(frames))
        with torch.no_grad():
            seg = torch.sigmoid(self.segmenter(x))[:, 0].numpy()
            probs = torch.softmax(self.classifier(x), dim=1).numpy()
        return seg, probs

    def predict_motion(self, motion: Motion, where: str = "") -> tuple[np.ndarray, np.ndarray]:
        self.check_skeleton(motion.skeleton, where)
        return self.predict(pose_features(motion))

    # ------------------------------------------------------------------ files
    def save(self, path: Path) -> Path:
        torch = import_torch(threads=None)
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        meta = {"format": FORMAT, "skeleton_signature": self.skeleton_signature,
                "joint_names": self.joint_names, "terminals": self.terminals,
                "sizes": self.autoencoder.sizes, "info": self.info}
        blob = {"meta": json.dumps(meta), "mean": torch.from_numpy(self.mean),
                "std": torch.from_numpy(self.std),
                "autoencoder": self.autoencoder.state_dict(),
                "segmenter": self.segmenter.state_dict(),
                "classifier": self.classifier.state_dict()}
        tmp = path.with_suffix(path.suffix + ".tmp")
        torch.save(blob, tmp)
        tmp.replace(path)
        return path


def load_model(path: Path | str | None = None) -> EmbeddingModel:
    torch = import_torch(threads=None)
    path = Path(path) if path else default_model_path()
    if not path.is_file():
        raise LibraryError("no embedding model here", where=str(path),
                           hint="train one with 'embed train --source DIR --out MODEL'")
    try:
        blob = torch.load(path, map_location="cpu", weights_only=True)
        meta = json.loads(blob["meta"])
    except Exception as exc:
        raise LibraryError(f"not an embedding model file ({exc.__class__.__name__})",
                           where=str(path),
                           hint="pass a .mgemb written by 'embed train', or leave out "
                                "--model for the shipped SNU model") from exc
    if meta.get("format") != FORMAT:
        raise LibraryError(f"unsupported model format {meta.get('format')!r}",
                           where=str(path), hint=f"this version reads {FORMAT}; retrain")
    sizes = meta["sizes"]
    ae = build_autoencoder(sizes[0], sizes[-1])
    ae.load_state_dict(blob["autoencoder"])
    feat = feature_size(sizes)
    seg = build_head(feat * WINDOW, 1)
    seg.load_state_dict(blob["segmenter"])
    cls = build_head(feat * WINDOW, len(meta["terminals"]))
    cls.load_state_dict(blob["classifier"])
    for net in (ae, seg, cls):
        net.eval()
    return EmbeddingModel(meta["skeleton_signature"], meta["joint_names"], meta["terminals"],
                          blob["mean"].numpy(), blob["std"].numpy(), ae, seg, cls,
                          meta.get("info", {}))
