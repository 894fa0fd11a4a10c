"""Audit of issue 7 (thesis table 4.1) on the shipped model and the real SNU capture.

The issue asks that an autoencoder with a 2-unit code reconstruct held-out frames at least as
well as PCA with 6 components (the thesis's finding), on the same data and error measure.
The shipped model records which whole takes it held out; PCA is fitted on the other takes.
"""

from __future__ import annotations

from pathlib import Path

import pytest

pytest.importorskip("torch")

from motion_grammar_addon.embedding.bundle import load_model  # noqa: E402
from motion_grammar_addon.embedding.corpus import load_corpus  # noqa: E402
from motion_grammar_addon.embedding.evaluate import reconstruction_table  # noqa: E402


def test_shipped_two_codes_reconstruct_as_well_as_six_components(shared_mocap: Path) -> None:
    model = load_model(None)
    assert model.code_size == 2
    held_names = set(model.info["held_out"])
    takes, _ = load_corpus([shared_mocap / "snu_basketball"], terminals=model.terminals)
    groups = {t.group for t in takes if (t.labels >= 0).any()}
    held = [t for t in takes if t.group in held_names]
    train = [t for t in takes if t.group not in held_names]
    # whole takes, about 15 % of the labelled ones
    assert held and 0.10 <= len(held_names & groups) / len(groups) <= 0.25
    table = reconstruction_table(model, train, held)
    ae = table["autoencoder (2 codes)"]
    assert ae < table["PCA (2 components)"]
    assert ae <= table["PCA (6 components)"], table
