"""What the labels allow: per terminal, in which capture sessions it was labelled and how
its motion differs between sessions (issue 16: the reason for the missed goals).

    .venv/bin/python bench/embedding_labels.py [--out bench/out]

No training. Per terminal and session: labelled frames and clips, median clip length,
median forward pelvis speed (leg lengths per second) and median spread of the hands'
vertical speed (``frames.root_features``): where one terminal is labelled, and how
differently it is performed from one session to the next.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from motion_grammar_addon.embedding.corpus import load_corpus, session_of  # noqa: E402

SHARED = REPO.parent / "shared" / "mocap"
SOURCES = [SHARED / "snu_basketball", SHARED / "snu_cmu69_retarget"]


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", type=Path, default=REPO / "bench" / "out")
    args = ap.parse_args()
    takes, terminals = load_corpus(SOURCES)
    labelled = [t for t in takes if (t.labels >= 0).any()]
    report = {}
    print(f"{'terminal':<12} {'session':<8} {'frames':>6} {'clips':>5} {'len':>5} "
          f"{'speed':>6} {'hands':>6}")
    for k, name in enumerate(terminals):
        per: dict[str, dict] = {}
        for t in labelled:
            mask = t.labels == k
            if not mask.any():
                continue
            s = session_of(t)
            d = per.setdefault(s, {"frames": 0, "clips": [], "speed": [], "hands": []})
            d["frames"] += int(mask.sum())
            d["clips"] += [b - a + 1 for a, b, c in t.clips if c == name]
            d["speed"].append(t.root[mask, 0])
            d["hands"].append(np.maximum(t.root[mask, 7], t.root[mask, 8]))
        out = {}
        for s, d in sorted(per.items()):
            out[s] = {"frames": d["frames"], "clips": len(d["clips"]),
                      "median_clip": float(np.median(d["clips"])) if d["clips"] else None,
                      "speed": round(float(np.median(np.concatenate(d["speed"]))), 2),
                      "hands": round(float(np.median(np.concatenate(d["hands"]))), 2)}
            o = out[s]
            print(f"{name:<12} {s:<8} {o['frames']:>6} {o['clips']:>5} "
                  f"{o['median_clip'] or 0:>5.0f} {o['speed']:>6.2f} {o['hands']:>6.2f}")
        report[name] = out
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "embedding_labels.json").write_text(json.dumps(report, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
