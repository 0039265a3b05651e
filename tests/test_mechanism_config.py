"""config/mechanism.yaml and its three arms: four runs the pipeline accepts, paired by
training seed, that differ only where the design says."""

from __future__ import annotations

from pathlib import Path

import pytest

from bonus_her.study.preset import read_study

ROOT = Path(__file__).resolve().parents[1]
BASE = ROOT / "config/mechanism.yaml"
ARMS = {  # run: (its file merged over the base, clip_return, reward_scale, cells)
    "mechanism": (None, True, 1.0, ("100:0:REF", "0:-1:B", "0:-1:G", "0:-10:NG", "50:-10:NG", "50:+1:B")),
    "mechanism-noclip": ("mechanism-noclip.yaml", False, 1.0,
                         ("100:0:REF", "0:-1:B", "0:-1:G", "0:-10:NG", "50:-10:NG", "50:+1:B")),
    "mechanism-scale": ("mechanism-scale.yaml", True, 11.0, ("100:0:REF",)),
    "mechanism-scale-noclip": ("mechanism-scale-noclip.yaml", False, 11.0, ("100:0:REF",)),
}


def arm(run: str):
    extra = ARMS[run][0]
    return read_study(ROOT, [BASE, *([ROOT / "config" / extra] if extra else [])])


@pytest.mark.parametrize("run", sorted(ARMS))
def test_each_arm_is_its_run_with_its_clip_scale_and_cells(run):
    study = arm(run)
    _, clip_return, scale, cells = ARMS[run]
    assert study.run == run
    assert (study.training.clip_return, study.training.clip_pos_returns, study.training.reward_scale) == (
        clip_return, True, scale)
    assert tuple(cell.label for cell in study.cells) == cells


def test_the_arms_share_seeds_and_every_other_setting():
    base = arm("mechanism")
    pilot = read_study(ROOT, [ROOT / "config/pilot.yaml"])
    assert base.training == pilot.training  # the clip arm trains as the pilot did
    assert not set(base.train_seeds) & {*pilot.train_seeds, *range(100, 148)}  # neither the pilot's nor the study's
    for run in ARMS:
        study = arm(run)
        assert study.train_seeds == base.train_seeds and study.test_seeds == base.test_seeds
        assert study.training.with_overrides(clip_return=True, reward_scale=1.0) == base.training
    assert len({arm(run).training.sha256() for run in ARMS}) == len(ARMS)
