"""A trained embedding: normalisation, skeleton, terminals, the networks' weights as arrays and
the decoding tables, in one file that numpy alone reads.

Format ``motion-grammar/embedding@2`` (``.mgemb``): a numpy ``.npz`` archive (no pickles)
holding ``meta`` (JSON text: format, skeleton signature and joint names, terminals, layer sizes,
head dilations, decoding settings, training info), ``mean``/``std``, the grammar's transition
table between terminals, the per-terminal minimum clip lengths and every weight under
``ae.*``/``head.*``. Inference (``predict``, ``discover``) runs in numpy; torch is needed only
to train. Loading refuses another format, and ``check_skeleton`` a motion of another skeleton,
with messages that say what to do.
"""

from __future__ import annotations

import json
import logging
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import LibraryError
from ..motion import Motion, Skeleton
from . import numpy_nets as nn
from .decode import grammar_label_spans, viterbi_segments
from .segments import ProposedClip, boundary_spans, clips_from_segments
from .frames import ROOT_FEATURES, pose_features, root_features, skeleton_signature

log = logging.getLogger(__name__)
FORMAT = "motion-grammar/embedding@2"
BOUNDARY_SMOOTH = 7         # frames of the box filter on the boundary output
Z_CLIP = 10.0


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
    arrays: dict[str, np.ndarray]
    dilations: list[int]
    transitions: np.ndarray              # (K, K) bool, from the grammar
    min_frames: np.ndarray               # (K,) shortest clip per terminal
    info: dict = field(default_factory=dict)
    boundary_smooth: int = BOUNDARY_SMOOTH
    root_inputs: bool = True             # the head also sees frames.root_features

    @property
    def sizes(self) -> list[int]:
        k = nn.ae_layers(self.arrays)
        return [int(self.arrays["ae.encoders.0.0.weight"].shape[1])] + [
            int(self.arrays[f"ae.encoders.{i}.0.weight"].shape[0]) for i in range(k)]

    @property
    def code_size(self) -> int:
        return self.sizes[-1]

    @property
    def root_size(self) -> int:
        """Root-motion values the head reads per frame: 0 without, 5 for models trained
        before the hand features, else ``frames.ROOT_FEATURES``."""
        if not self.root_inputs:
            return 0
        if "head.inp.weight" not in self.arrays:
            return ROOT_FEATURES
        return int(self.arrays["head.inp.weight"].shape[1]) - sum(self.sizes[1:])

    def check_skeleton(self, skeleton: Skeleton, where: str = "") -> None:
        if skeleton_signature(skeleton) != self.skeleton_signature:
            raise LibraryError(
                f"the embedding model was trained for another skeleton "
                f"({len(self.joint_names)} joints starting {self.joint_names[:3]}), this "
                f"motion has {skeleton.num_joints} joints starting {skeleton.names[:3]}",
                where=where, hint="train a model on this skeleton with 'embed train' (or the "
                                  "Train embedding button) and choose it as the model")

    def standardise(self, frames: np.ndarray) -> np.ndarray:
        """Per-value standard scores, clipped to ±``Z_CLIP``: a joint that never moved in the
        training takes (its standard deviation at the floor) must not blow up on a take where
        it moves."""
        return np.clip((frames - self.mean) / self.std, -Z_CLIP, Z_CLIP).astype(np.float32)

    # ------------------------------------------------------------------ inference (numpy)
    def features(self, frames: np.ndarray) -> np.ndarray:
        """(F, 256 + 128 + 32 + code) autoencoder features of raw pose features."""
        return nn.ae_features(self.arrays, self.standardise(frames))

    def encode(self, frames: np.ndarray) -> np.ndarray:
        """(F, code) codes of raw pose features."""
        return nn.ae_encode_all(self.arrays, self.standardise(frames))[-1]

    def reconstruct(self, frames: np.ndarray) -> np.ndarray:
        """Reconstruction in standardised units (the table 4.1 error measure)."""
        return nn.ae_reconstruct(self.arrays, self.standardise(frames))

    def head_input(self, frames: np.ndarray, root: np.ndarray | None) -> np.ndarray:
        """What the temporal head reads per frame: autoencoder features (+ root motion)."""
        feats = self.features(frames)
        if not self.root_inputs:
            return feats
        if root is None:
            raise ValueError("this model's head reads root motion: pass root_features")
        return np.concatenate([feats, root[:, :self.root_size].astype(np.float32)], axis=1)

    def predict_features(self, feats: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        logits = nn.temporal_head(self.arrays, feats, self.dilations)
        k = len(self.terminals)
        return nn.sigmoid(logits[:, k]), nn.softmax(logits[:, :k])

    def predict(self, frames: np.ndarray, root: np.ndarray | None = None,
                ) -> tuple[np.ndarray, np.ndarray]:
        """Per frame: boundary probability (F,) and terminal probabilities (F, K) from pose
        features (and ``frames.root_features``)."""
        return self.predict_features(self.head_input(frames, root))

    def predict_motion(self, motion: Motion, where: str = "") -> tuple[np.ndarray, np.ndarray]:
        self.check_skeleton(motion.skeleton, where)
        return self.predict(pose_features(motion), root_features(motion))

    def decode(self, boundary: np.ndarray, probs: np.ndarray, *, grammar: bool = True,
               min_frames: np.ndarray | None = None, frames: bool = False,
               ) -> list[ProposedClip]:
        """Clips from frame outputs (``decode.py``): spans between minima of the boundary
        output labelled by a Viterbi pass over the grammar's transitions and the library's
        minimum lengths; ``grammar=False`` labels each span on its own. ``frames=True``
        decodes frame by frame instead (the first design, kept for comparison)."""
        minimum = self.min_frames if min_frames is None else min_frames
        k = len(self.terminals)
        allowed = self.transitions if grammar else np.ones((k, k), dtype=bool)
        if frames:
            segments = viterbi_segments(probs, boundary, minimum, allowed)
        else:
            spans = boundary_spans(boundary, self.boundary_smooth)
            segments = grammar_label_spans(spans, probs, allowed, minimum if grammar else None)
        return clips_from_segments(segments, probs, self.terminals)

    # ------------------------------------------------------------------ files
    def save(self, path: Path) -> Path:
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        meta = {"format": FORMAT, "skeleton_signature": self.skeleton_signature,
                "joint_names": self.joint_names, "terminals": self.terminals,
                "sizes": self.sizes, "dilations": self.dilations,
                "boundary_smooth": self.boundary_smooth, "root_inputs": self.root_inputs,
                "info": self.info}
        tmp = path.with_name(path.name + ".tmp")
        with open(tmp, "wb") as fh:
            np.savez_compressed(fh, meta=np.array(json.dumps(meta)), mean=self.mean,
                                std=self.std, transitions=self.transitions,
                                min_frames=self.min_frames, **self.arrays)
        tmp.replace(path)
        return path


def load_model(path: Path | str | None = None) -> EmbeddingModel:
    path = Path(path) if path else default_model_path()
    if not path.is_file():
        raise LibraryError("no embedding model here", where=str(path),
                           hint="train one with 'embed train --source DIR --out MODEL'")
    try:
        with np.load(path, allow_pickle=False) as data:
            blob = {k: data[k] for k in data.files}
        meta = json.loads(str(blob.pop("meta")))
    except (OSError, ValueError, KeyError, zipfile.BadZipFile) as exc:
        raise LibraryError(f"not an embedding model file of this version "
                           f"({exc.__class__.__name__})", where=str(path),
                           hint="pass a .mgemb written by 'embed train' of this version (older "
                                "torch-pickled models must be retrained), or leave out --model "
                                "for the shipped SNU model") from exc
    if meta.get("format") != FORMAT:
        raise LibraryError(f"unsupported model format {meta.get('format')!r}",
                           where=str(path), hint=f"this version reads {FORMAT}; retrain")
    arrays = {k: v.astype(np.float32) for k, v in blob.items()
              if k.startswith(("ae.", "head."))}
    return EmbeddingModel(meta["skeleton_signature"], meta["joint_names"], meta["terminals"],
                          blob["mean"].astype(np.float32), blob["std"].astype(np.float32),
                          arrays, list(meta["dilations"]), blob["transitions"].astype(bool),
                          blob["min_frames"].astype(np.int64), meta.get("info", {}),
                          int(meta.get("boundary_smooth", BOUNDARY_SMOOTH)),
                          bool(meta.get("root_inputs", False)))
