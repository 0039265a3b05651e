"""A training can be watched and traced: TensorBoard scalars per epoch, provenance in every
result file, a live bar at a terminal and plain timestamped lines in a log."""

from __future__ import annotations

import io
import json
import re
import time
from pathlib import Path

import pytest
from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

from bonus_her import cli
from bonus_her.training.display import EpochDisplay
from bonus_her.training.provenance import provenance

SETTINGS = "episodes: 8\nn_cycles: 1\nn_batches: 2\nbatch_size: 16\nn_test_rollouts: 1\nhidden_units: 16\n" \
           "buffer_size: 600\nenv_id: FetchReach-v4\nhorizon: 10\n"
SCALARS = {"test/success_rate", "test/reward", "train/success_rate", "train/reward", "loss/critic", "loss/actor",
           "train/mean_Q", "stats_o/mean_norm", "stats_o/std_norm", "stats_g/mean_norm", "stats_g/std_norm",
           "speed/episodes_per_second"}


@pytest.fixture(scope="module")
def trained(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("watched")
    (root / "settings.yaml").write_text(SETTINGS)
    assert cli.main(["train", "--cell", "50:-1:B", "--config", str(root / "settings.yaml"), "--out", str(root / "cell"),
                     "--tensorboard", str(root / "events")]) == 0
    return root


def test_tensorboard_events_hold_every_scalar_of_every_epoch(trained):
    events = EventAccumulator(str(trained / "events"))
    events.Reload()
    assert set(events.Tags()["scalars"]) == SCALARS
    curve = (trained / "cell" / "curve.csv").read_text().splitlines()[1:]
    success = events.Scalars("test/success_rate")
    assert [event.step for event in success] == [int(line.split(",")[1]) for line in curve]  # episodes
    assert [round(event.value, 6) for event in success] == [round(float(line.split(",")[6]), 6) for line in curve]
    assert all(event.value > 0 for event in events.Scalars("loss/critic"))


def write_steps_10_20_30(directory: Path) -> None:
    from bonus_her.training.tensorboard_log import EpochLog

    first = EpochLog(directory)
    for step in (10, 20, 30):
        first.scalars(step, {"x": float(step)})
    first.close()


def resume_at_20_and_read(directory: Path) -> list[tuple[int, float]]:
    """Resumed from the checkpoint of step 20: the event of step 30 was written after it."""
    from bonus_her.training.tensorboard_log import EpochLog

    second = EpochLog(directory, resumed_at_episode=20)
    second.scalars(30, {"x": 31.0})
    second.close()
    events = EventAccumulator(str(directory))
    events.Reload()
    return [(event.step, event.value) for event in events.Scalars("x")]


def test_a_resumed_run_keeps_one_event_per_step(tmp_path):
    write_steps_10_20_30(tmp_path)
    assert resume_at_20_and_read(tmp_path) == [(10, 10.0), (20, 20.0), (30, 31.0)]


def test_a_run_resumed_within_the_second_of_the_earlier_file_still_sorts_after_it(tmp_path):
    """TensorBoard reads event files in name order, and a name starts with its writer's second.
    Forced here: the first file is stamped a second ahead, with a tail that sorts after any
    counter, so a writer that did not wait for that second to pass would sort before it."""
    from bonus_her.training.tensorboard_log import EVENT_FILE_PREFIX

    write_steps_10_20_30(tmp_path)
    [written] = list(tmp_path.iterdir())
    written.rename(tmp_path / f"{EVENT_FILE_PREFIX}{int(time.time()) + 1:010d}.host.1.~")
    assert resume_at_20_and_read(tmp_path) == [(10, 10.0), (20, 20.0), (30, 31.0)]


def test_train_and_evaluation_results_record_where_they_were_computed(trained):
    summary = json.loads((trained / "cell" / "train.json").read_text())
    record = summary["provenance"]
    for key in ("git_commit", "git_dirty", "hostname", "cpu", "torch_threads", "platform", "device", "device_name",
                "versions"):
        assert key in record, key
    assert record["torch_threads"] == 1 and record["versions"]["torch"].startswith("2.13")
    assert re.fullmatch(r"[0-9a-f]{40}", record["git_commit"])  # the tests run from a checkout
    out = trained / "eval.json"
    assert cli.main(["evaluate", "--model", str(trained / "cell" / "model.safetensors"), "--seed", "5",
                     "--episodes", "2", "--out", str(out)]) == 0
    assert json.loads(out.read_text())["provenance"]["hostname"] == record["hostname"]


def test_provenance_outside_a_checkout_gives_the_package_version(monkeypatch):
    from bonus_her.training import provenance as module

    monkeypatch.setattr(module, "_git", lambda *args: None)
    record = provenance()
    assert record["git_commit"] is None and record["package"] == module.versions()["bonus-her"]


ROW = {"episodes": 40, "train_reward": -9.5, "test_success_rate": 0.25, "test_reward": -7.0}


class Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_a_log_file_gets_one_timestamped_line_per_epoch():
    stream = io.StringIO()
    display = EpochDisplay(stream, "50:-1:B seed 3", total_cycles=4, done_cycles=0)
    for cycle in range(1, 5):
        display.cycle_done()
        if cycle % 2 == 0:
            display.epoch_done(cycle // 2, 2, cycle, ROW)
    display.close()
    lines = stream.getvalue().splitlines()
    assert len(lines) == 2
    assert re.match(r"^\d{4}-\d\d-\d\d \d\d:\d\d:\d\d \[50:-1:B seed 3\] epoch 1/2 episodes 40 .*test_success 0\.250 "
                    r".*\(\d+:\d\d:\d\d left\)$", lines[0]), lines[0]
    assert "\r" not in stream.getvalue()


def test_a_terminal_gets_a_live_bar_with_the_time_left():
    stream = Terminal()
    display = EpochDisplay(stream, "50:-1:B seed 3", total_cycles=4, done_cycles=0)
    for cycle in range(1, 5):
        display.cycle_done()
    display.epoch_done(2, 2, 4, ROW)
    display.close()
    text = stream.getvalue()
    assert "\r" in text and "4/4" in text and "test_success=0.250" in text
    assert "epoch 2/2 episodes 40" in text  # the epoch's summary line, printed above the bar


def test_loss_scalars_are_means_over_the_updates_made_in_a_partial_epoch():
    from bonus_her.study.cells import Cell
    from bonus_her.study.config import TrainConfig
    from bonus_her.training.train import Trainer

    # Two cycles of an epoch of five: the last (only) epoch is partial.
    config = TrainConfig(env_id="FetchReach-v4", horizon=10, episodes=8, n_cycles=5, n_batches=3, batch_size=16,
                         n_test_rollouts=1, hidden_units=16, buffer_size=600)
    trainer = Trainer(Cell.parse("50:-1:B"), config, seed=3)
    returned = []
    update = trainer.agent.update
    trainer.agent.update = lambda batches: returned.append(update(batches)) or returned[-1]
    for _ in range(config.total_cycles):
        trainer.run_cycle()
    scalars = trainer.scalars(trainer.finish_epoch(), seconds=1.0, episodes=8)
    assert len(returned) == 6
    critic, actor, mean_q = (sum(returned) / len(returned)).tolist()
    assert (scalars["loss/critic"], scalars["loss/actor"], scalars["train/mean_Q"]) == pytest.approx((critic, actor, mean_q))


def test_finished_trainings_with_other_settings_are_found_and_named(tmp_path):
    import json

    from bonus_her.study.config import TrainConfig
    from bonus_her.study.status import finished_with_other_settings, settings_change_line

    now = TrainConfig(actor_lr=0.0005)
    for cell, used in (("P0_B1_B", TrainConfig()), ("P50_B-1_B", TrainConfig(polyak=0.9)), ("P100_B0_REF", now)):
        (tmp_path / "cells" / cell / "seed0").mkdir(parents=True)
        (tmp_path / "cells" / cell / "seed0" / "train.json").write_text(json.dumps({"config": used.to_dict()}))
    (tmp_path / "cells" / "P10_B-5_NG" / "seed0").mkdir(parents=True)
    (tmp_path / "cells" / "P10_B-5_NG" / "seed0" / "train.json").write_text("{damaged")  # left to collect_run
    count, changed = finished_with_other_settings(tmp_path, now)
    assert count == 2
    assert changed == {"actor_lr": ([0.001], 0.0005), "polyak": ([0.9], 0.95)}
    assert settings_change_line("x", count, changed) == (
        "results/x holds 2 finished trainings with other settings (actor_lr 0.001 -> 0.0005, polyak 0.9 -> 0.95); "
        "to keep them, give this config another run: name; to replace them, add --config replace_finished=true")
    assert finished_with_other_settings(tmp_path / "none", now) == (0, {})


def test_the_cost_of_the_paper_grid_is_stated():
    from bonus_her.study.cost import cost_line, speed_of
    from bonus_her.study.preset import read_study

    study = read_study(Path("."))
    assert cost_line(study, 76, speed_of([])) == (
        "run paper: 76 trainings to run, 96,000 episodes each: about 494 core-hours (4.1 episodes per core-second: "
        "bench/throughput.py, FetchSlide-v4 fp32 on a 2-core Xeon; none of this run's trainings has finished)")
