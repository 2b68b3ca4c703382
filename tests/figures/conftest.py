import os
import sys

import pytest

os.environ.setdefault("MPLBACKEND", "Agg")
sys.path.insert(0, os.path.dirname(__file__))


@pytest.fixture(scope="session")
def mdps():
    from rdabs.domains import build

    return {name: build(name) for name in ("four_rooms", "taxi", "doorkey")}


@pytest.fixture()
def panels(mdps):
    import synthetic as syn

    return [syn.make_panel(name, mdps[name], rng_seed=i) for i, name in enumerate(("four_rooms", "taxi", "doorkey"))]
