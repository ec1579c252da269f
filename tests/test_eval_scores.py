"""Per-setting scores, the failure confusion and the Table 2 report, from hand-made index rows."""

from __future__ import annotations

import json

import pandas as pd
import pytest

from eval.report import Baselines, metrics_document, render_report
from eval.scores import check_index, failure_confusion, score_settings
from pipeline.stats import wilson_interval


def _row(
    setting: str,
    seed: int,
    *,
    success: bool,
    complete: bool = True,
    picked_material: str | None = None,
    rounds: int = 3,
    invalid: int = 0,
    knocks: int = 1,
    touches: int = 0,
    weighs: int = 1,
) -> dict:
    agent, sound_mode = setting.rsplit("-", 1)
    return {
        "episode_id": f"{setting}-s{seed}",
        "setting": setting,
        "agent": agent,
        "sound_mode": sound_mode,
        "seed": seed,
        "success": success,
        "complete": complete,
        "rounds": rounds,
        "invalid_commands": invalid,
        "target_material": "glass",
        "picked_material": "glass" if success else picked_material,
        "end_reason": "picked" if complete else "error",
        "error": None if complete else "RuntimeError: boom",
        "actions_knock_on": knocks,
        "actions_touch": touches,
        "actions_weigh": weighs,
        "actions_pick_up": 1 if complete else 0,
    }


@pytest.fixture()
def index() -> pd.DataFrame:
    return pd.DataFrame(
        [
            _row("bayes-distinct", 1, success=True, rounds=2),
            _row("bayes-distinct", 2, success=True, rounds=4),
            _row("bayes-distinct", 3, success=False, picked_material="metal", invalid=2),
            _row("bayes-distinct", 4, success=False, complete=False),
            _row("random-indistinct", 1, success=False, picked_material="metal"),
            _row("random-indistinct", 2, success=False, picked_material="metal"),
            _row("random-indistinct", 3, success=False, picked_material=None, knocks=0, weighs=0),
        ]
    )


def test_scores_count_complete_episodes_only(index):
    bayes, random = score_settings(index, order=["bayes-distinct", "random-indistinct"])
    assert (bayes.episodes, bayes.complete, bayes.incomplete, bayes.successes) == (4, 3, 1, 2)
    assert bayes.success_rate == pytest.approx(2 / 3)
    assert (bayes.ci_low, bayes.ci_high) == pytest.approx(wilson_interval(2, 3))
    assert bayes.mean_rounds == pytest.approx(3.0)
    assert bayes.mean_actions == pytest.approx({"knock_on": 1.0, "touch": 0.0, "weigh": 1.0, "pick_up": 1.0})
    # 9 valid skill calls + 2 invalid commands over the complete episodes
    assert bayes.invalid_command_rate == pytest.approx(2 / 11)
    assert bayes.end_reasons == {"error": 1, "picked": 3}
    assert random.success_rate == 0.0


def test_scores_follow_the_given_order(index):
    names = [s.setting for s in score_settings(index, order=["random-indistinct", "bayes-distinct"])]
    assert names == ["random-indistinct", "bayes-distinct"]


def test_failure_confusion_counts_what_was_picked_instead(index):
    confusion = failure_confusion(index)
    rows = {(r.setting, r.target_material, r.picked_material): r.episodes for r in confusion.itertuples()}
    assert rows == {
        ("bayes-distinct", "glass", "metal"): 1,
        ("random-indistinct", "glass", "metal"): 2,
        ("random-indistinct", "glass", "nothing"): 1,
    }


def test_report_sets_ours_beside_the_papers_table_2(index):
    scores = score_settings(index)
    report = render_report(
        scores, failure_confusion(index), Baselines(sound_accuracy=0.9333), "index.parquet"
    )
    bayes_line = next(line for line in report.splitlines() if line.startswith("| `bayes` |"))
    assert "text-davinci-003" in bayes_line
    assert "66.67% [20.8, 93.9] (n=3)" in bayes_line
    assert "90.57%" in bayes_line and "56.67%" in bayes_line
    theory_line = next(line for line in report.splitlines() if line.startswith("| sound-only"))
    assert "89.18%" in theory_line  # ours at p = 93.33% equals the paper's
    assert "| `random-indistinct` | 3 / 3 | 0 |" in report
    assert "1 incomplete episode(s)" in report


def test_metrics_document_is_plain_json(index):
    document = metrics_document(score_settings(index), Baselines(sound_accuracy=None))
    text = json.dumps(document, allow_nan=False)  # NaN would break `dvc metrics show`
    assert json.loads(text)["settings"]["bayes-distinct"]["complete"] == 3
    assert document["baselines"]["sound_only_theory"] is None
    assert document["baselines"]["chance"] == pytest.approx(1 / 3, abs=1e-6)


def test_index_without_a_needed_column_is_refused(index):
    with pytest.raises(ValueError, match=r"some/index.parquet lacks column\(s\) success"):
        check_index(index.drop(columns=["success"]), "some/index.parquet")
