"""Inference of the trained networks in plain numpy (no torch at run time).

The model file stores every weight as an array; these functions compute exactly what the
torch modules of ``model.py`` compute (float32, same layer order), so ``Discover clips`` runs
in a Blender without torch. Weight names follow the torch ``state_dict`` keys.

- Stacked autoencoder: encoder ``Linear`` + ``tanh`` per hidden layer, linear code; the head
  features are every encoder layer's output side by side.
- Temporal head: a per-frame input projection, residual blocks of dilated 3-tap convolutions
  over time (``same`` padding by edge repetition, ReLU), optionally a residual bidirectional
  GRU over the whole take, and a per-frame output layer giving ``K`` class logits and one
  boundary logit.
"""

from __future__ import annotations

from typing import Mapping

import numpy as np

Arrays = Mapping[str, np.ndarray]


def _linear(x: np.ndarray, w: np.ndarray, b: np.ndarray) -> np.ndarray:
    return x @ w.T + b


def ae_layers(arrays: Arrays) -> int:
    return sum(1 for k in arrays if k.startswith("ae.encoders.") and k.endswith(".0.weight"))


def ae_encode_all(arrays: Arrays, x: np.ndarray) -> list[np.ndarray]:
    """Outputs of every encoder layer for standardised frames ``x`` (F, D)."""
    n = ae_layers(arrays)
    outputs = []
    for k in range(n):
        x = _linear(x, arrays[f"ae.encoders.{k}.0.weight"], arrays[f"ae.encoders.{k}.0.bias"])
        if k < n - 1:
            x = np.tanh(x)
        outputs.append(x.astype(np.float32))
    return outputs


def ae_features(arrays: Arrays, x: np.ndarray) -> np.ndarray:
    """(F, sum of layer sizes): the frozen per-frame features the heads see."""
    return np.concatenate(ae_encode_all(arrays, x), axis=1)


def ae_reconstruct(arrays: Arrays, x: np.ndarray) -> np.ndarray:
    z = ae_encode_all(arrays, x)[-1]
    for k in reversed(range(ae_layers(arrays))):
        z = _linear(z, arrays[f"ae.decoders.{k}.0.weight"], arrays[f"ae.decoders.{k}.0.bias"])
        if k > 0:
            z = np.tanh(z)
    return z.astype(np.float32)


def dilated_conv(x: np.ndarray, w: np.ndarray, b: np.ndarray, dilation: int) -> np.ndarray:
    """``Conv1d`` over time with kernel ``w`` (C_out, C_in, 3) on ``x`` (F, C_in); the
    sequence is padded by repeating its edge frames (torch ``padding_mode='replicate'``)."""
    f = len(x)
    idx = np.arange(f)
    out = np.broadcast_to(b, (f, w.shape[0])).astype(np.float32).copy()
    for tap in range(w.shape[2]):
        shift = (tap - w.shape[2] // 2) * dilation
        out += x[np.clip(idx + shift, 0, f - 1)] @ np.ascontiguousarray(w[:, :, tap].T)
    return out


def _sigmoid(x: np.ndarray) -> np.ndarray:
    return 0.5 * (1.0 + np.tanh(0.5 * x))


def gru_direction(arrays: Arrays, x: np.ndarray, suffix: str) -> np.ndarray:
    """One direction of torch's ``GRU`` (gates r, z, n) over ``x`` (F, C_in) from a zero
    state; ``suffix`` ``""`` forward, ``"_reverse"`` backward (run over reversed time)."""
    w_ih, b_ih = arrays[f"head.gru.weight_ih_l0{suffix}"], arrays[f"head.gru.bias_ih_l0{suffix}"]
    w_hh, b_hh = arrays[f"head.gru.weight_hh_l0{suffix}"], arrays[f"head.gru.bias_hh_l0{suffix}"]
    size = w_hh.shape[1]
    gates_x = _linear(x[::-1] if suffix else x, w_ih, b_ih).astype(np.float32)   # (F, 3H)
    w_hh_t = np.ascontiguousarray(w_hh.T)
    h = np.zeros(size, dtype=np.float32)
    out = np.empty((len(x), size), dtype=np.float32)
    for t in range(len(x)):
        gx = gates_x[t]
        gh = h @ w_hh_t + b_hh
        r = _sigmoid(gx[:size] + gh[:size])
        z = _sigmoid(gx[size:2 * size] + gh[size:2 * size])
        n = np.tanh(gx[2 * size:] + r * gh[2 * size:])
        h = (1 - z) * n + z * h
        out[t] = h
    return out[::-1] if suffix else out


def temporal_head(arrays: Arrays, feats: np.ndarray, dilations: list[int]) -> np.ndarray:
    """(F, K + 1) logits: ``K`` terminals, then the boundary."""
    h = np.maximum(_linear(feats, arrays["head.inp.weight"], arrays["head.inp.bias"]), 0)
    for k, d in enumerate(dilations):
        h = h + np.maximum(dilated_conv(h, arrays[f"head.blocks.{k}.weight"],
                                        arrays[f"head.blocks.{k}.bias"], d), 0)
    if "head.gru.weight_ih_l0" in arrays:
        h = h + np.concatenate([gru_direction(arrays, h, ""),
                                gru_direction(arrays, h, "_reverse")], axis=1)
    return _linear(h, arrays["head.out.weight"], arrays["head.out.bias"]).astype(np.float32)


def softmax(logits: np.ndarray) -> np.ndarray:
    z = logits - logits.max(axis=1, keepdims=True)
    e = np.exp(z)
    return e / e.sum(axis=1, keepdims=True)


def sigmoid(x: np.ndarray) -> np.ndarray:
    return 0.5 * (1.0 + np.tanh(0.5 * x))
