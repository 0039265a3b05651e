"""The training settings' record form: baselines' two clip switches replaced the one
`clip_target`, and a committed training's records (train.json, its hash) must still be the
ones the study's settings give."""

from __future__ import annotations

import itertools
import json
from pathlib import Path

import pytest

from bonus_her.common.errors import UserError
from bonus_her.study.config import TrainConfig, config_from_record
from bonus_her.study.preset import read_study
from bonus_her.study.status import settings_differing

ROOT = Path(__file__).resolve().parents[1]
PILOT = ROOT / "validation/study/study-pilot/cells"
NOCLIP = ROOT / "validation/study/study-pilot-noclip/cells"


def recorded(path: Path) -> dict:
    return json.loads(path.read_text())


@pytest.mark.parametrize("configfile, records", [
    ("config/pilot.yaml", sorted(PILOT.glob("*/seed*/train.json"))),
    ("config/diagnostic-noclip.yaml", sorted(NOCLIP.glob("*/seed*/train.json"))),
], ids=["pilot", "diagnostic-noclip"])
def test_committed_trainings_record_what_their_configs_give(configfile, records):
    """Every committed training's settings and hash are its config's now: the pilot's with
    both bounds (the default), the diagnostic's with neither."""
    training = read_study(ROOT, [ROOT / configfile]).training
    assert records
    for path in records:
        summary = recorded(path)
        assert summary["config"] == training.to_dict(), path
        assert summary["config_sha256"] == training.sha256(), path
        assert config_from_record(summary["config"]) == training


def test_the_default_clip_hashes_as_a_committed_pilot_training_recorded():
    summary = recorded(PILOT / "P100_B0_REF/seed0/train.json")
    pilot = read_study(ROOT, [ROOT / "config/pilot.yaml"]).training
    assert (pilot.clip_return, pilot.clip_pos_returns, pilot.reward_scale) == (True, True, 1.0)
    assert pilot.sha256() == summary["config_sha256"]


def test_the_diagnostics_records_read_as_both_bounds_off():
    for path in sorted(NOCLIP.glob("*/seed*/train.json")):
        settings = config_from_record(recorded(path)["config"])
        assert (settings.clip_return, settings.clip_pos_returns) == (False, False)


@pytest.mark.parametrize("clip_return, clip_pos_returns", list(itertools.product([True, False], repeat=2)))
def test_agreeing_switches_are_recorded_as_clip_target_and_mixed_ones_each(clip_return, clip_pos_returns):
    settings = TrainConfig(clip_return=clip_return, clip_pos_returns=clip_pos_returns)
    record = settings.to_dict()
    if clip_return == clip_pos_returns:
        assert record["clip_target"] is clip_return
        assert "clip_return" not in record and "clip_pos_returns" not in record
    else:
        assert "clip_target" not in record
        assert (record["clip_return"], record["clip_pos_returns"]) == (clip_return, clip_pos_returns)
    assert config_from_record(record) == settings
    # clip_target sits where the one setting stood, so a record's order is the earlier one's.
    names = list(record)
    assert names[names.index("max_u") + 1] in ("clip_target", "clip_return")


def test_every_clip_and_scale_has_its_own_hash():
    combinations = [TrainConfig(clip_return=low, clip_pos_returns=high, reward_scale=scale)
                    for low, high, scale in itertools.product([True, False], [True, False], [1.0, 11.0])]
    assert len({settings.sha256() for settings in combinations}) == len(combinations)
    for settings in combinations:
        assert config_from_record(settings.to_dict()) == settings


def test_a_reward_scale_of_one_leaves_the_record_and_hash_as_before():
    plain, one = TrainConfig(), TrainConfig(reward_scale=1)
    assert "reward_scale" not in one.to_dict()
    assert one.to_dict() == plain.to_dict() and one.sha256() == plain.sha256()
    scaled = TrainConfig(reward_scale=11)
    assert scaled.to_dict()["reward_scale"] == 11.0 and scaled.sha256() != plain.sha256()


def test_a_record_with_clip_target_beside_a_switch_is_refused():
    record = {**TrainConfig().to_dict(), "clip_return": False}
    with pytest.raises(UserError, match="clip_target beside clip_return or clip_pos_returns"):
        config_from_record(record)


def test_a_record_of_other_clip_or_scale_is_a_training_with_other_settings():
    noclip = recorded(NOCLIP / "P0_B-10_NG/seed0/train.json")["config"]
    pilot = read_study(ROOT, [ROOT / "config/pilot.yaml"]).training
    assert settings_differing(noclip, pilot) == {"clip_return", "clip_pos_returns"}
    assert settings_differing(pilot.to_dict(), pilot) == set()
    scaled = {**pilot.to_dict(), "reward_scale": 11.0}
    assert settings_differing(scaled, pilot) == {"reward_scale"}
