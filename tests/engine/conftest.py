"""Engine-suite fixtures shared by several test modules (the shipped sample library and
grammar, the text side's verb mapper)."""

from __future__ import annotations

import pytest


@pytest.fixture(scope="session")
def vector_cache(tmp_path_factory):
    """The GloVe KeyedVectors cache in a temporary folder, not the user's."""
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("MOTION_GRAMMAR_CACHE", str(tmp_path_factory.mktemp("glove-cache")))
        yield


@pytest.fixture(scope="session")
def sample_library():
    from motion_grammar_addon.library import default_library_path, load_library
    return load_library(default_library_path())


@pytest.fixture(scope="session")
def grammar():
    """The shipped basketball grammar (the thesis appendix plus the held-ball ending)."""
    from motion_grammar_addon.grammar import load_grammar
    return load_grammar("basketball")


@pytest.fixture(scope="session")
def library_mapper(sample_library, vector_cache):
    """Verbs -> the shipped library's labels."""
    from motion_grammar_addon.text import VerbMapper
    return VerbMapper(sorted(sample_library.terminals()))
