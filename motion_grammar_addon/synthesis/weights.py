"""Weights of the plausibility terms (thesis eqs. 3.6-3.7), documented and overridable.

-log P(Z) = g_user / w_user + sum_k f_k / c_k + g_smooth / w_smooth + g_collision / w_collision
            + g_effort / w_effort (+ the barrier beyond each rule's tolerance, see
            ``docs/synthesis.md``). Every ``c_*`` divides a raw error in its natural unit
            (metres, radians, frames), so ``c_path = 0.5`` means "half a metre off the drawn path
            costs one nat". Override any value with ``Weights(c_path=0.3)`` or
            ``Weights.from_dict({...})``.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields


@dataclass(frozen=True)
class Weights:
    """Divisors of eq. 3.6/3.7 (larger = weaker term). ``inf`` switches a term off."""

    w_user: float = 0.25          # w1: per missing pattern symbol (only 0 is structurally valid)
    w_smooth: float = 4.0         # w2: transition cost, normalised so the library median is 1
    w_collision: float = 0.25     # w3: per colliding pair (binary per pair, as in the thesis)
    w_effort: float = 60.0        # w4: metres travelled by all players (secondary goal)
    c_pos: float = 0.5            # metres from a required position (path ends, stay points)
    c_path: float = 0.6           # metres of mean deviation from a drawn path
    c_dir: float = 0.6            # radians of facing error (pass to receiver, shot to rim)
    c_synch: float = 6.0          # frames outside the synchronisation window
    c_dist: float = 0.5           # metres outside a distance band (shot, guard, feint)
    c_line: float = 1.5           # metres off the opponent-rim line (defenders)
    c_order: float = 8.0          # frames a step/precedence link runs backward
    c_cover: float = 20.0         # frames a player stops before the play ends
    c_extra: float = 0.25         # per action the diagram does not ask for (extra pass, shot)
    barrier: float = 4.0          # extra nats per tolerance unit beyond a rule's tolerance

    def to_dict(self) -> dict[str, float]:
        return asdict(self)

    @classmethod
    def from_dict(cls, values: dict[str, float]) -> "Weights":
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(values) - known)
        if unknown:
            from ..errors import SynthesisError
            raise SynthesisError(f"unknown weight(s) {', '.join(unknown)}",
                                 hint=f"known weights: {', '.join(sorted(known))}")
        return cls(**{k: float(v) for k, v in values.items()})
