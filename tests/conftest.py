import shutil

import numpy as np
import pytest
from _pytest import nodes

# mutmut 3.8, the mutation tester configured in pyproject.toml, reads the private
# Item._nodeid, which pytest 9 dropped; the public nodeid is the same string.
if not hasattr(nodes.Node, "_nodeid"):
    nodes.Node._nodeid = property(lambda node: node.nodeid)

from bonus_her.study.config import TrainConfig


@pytest.fixture
def tiny_config() -> TrainConfig:
    """A few cycles of real FetchSlide physics: enough to exercise every part of the loop."""
    return TrainConfig(
        episodes=24, n_cycles=2, n_batches=3, batch_size=32, n_test_rollouts=1,
        hidden_units=32, buffer_size=60 * 4,
    )


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(12345)


@pytest.fixture(scope="session")
def tiny_run(tmp_path_factory):
    """The tiny preset run once, locally, for every test that inspects or compares with it."""
    from pipeline_helpers import snakemake, workdir

    cwd = workdir(tmp_path_factory.mktemp("tiny"))
    result = snakemake(cwd, "--configfile", "config/tiny.yaml")
    assert result.returncode == 0, result.stderr[-3000:]
    if shutil.which("latexmk"):
        assert "bonus-her: finished: results/tiny/paper.pdf (its tables and figures beside it)" in result.stderr
    return cwd
