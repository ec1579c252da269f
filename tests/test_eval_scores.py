"""Per-setting scores, the failure confusion and the per-protocol report, from hand-made index rows."""

from __future__ import annotations

import hashlib
import json

import numpy as np
import pandas as pd
import pytest

from eval.plots import success_frame
from eval.report import Baselines, bits_rows, metrics_document, render_report
from eval.scores import check_index, failure_confusion, score_settings
from eval.source import load_episodes
from eval.stats import SoundAccuracy, sound_only_success
from pipeline.perception.calibration import Calibration
from pipeline.record.index import Duplicate
from pipeline.stats import wilson_interval

NO_PROMPT_HASH = hashlib.sha256(b"").hexdigest()  # what a planner records
MODES = ("distinct", "indistinct")


def _row(
    setting: str,
    seed: int,
    *,
    success: bool,
    complete: bool = True,
    picked_material: str | None = None,
    rounds: int = 3,
    invalid: int = 0,
    command_lines: int | None = None,
    knocks: int = 1,
    touches: int = 0,
    weighs: int = 1,
) -> dict:
    protocol, rest = setting.split("-", 1)
    agent, sound_mode = rest.rsplit("-", 1)
    return {
        "episode_id": f"{setting}-s{seed}",
        "setting": setting,
        "protocol": protocol,
        "agent": agent,
        "sound_mode": sound_mode,
        "seed": seed,
        "success": success,
        "complete": complete,
        "rounds": rounds,
        "invalid_commands": invalid,
        "command_lines": rounds if command_lines is None else command_lines,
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
            _row("paper-bayes-distinct", 1, success=True, rounds=2),
            _row("paper-bayes-distinct", 2, success=True, rounds=4),
            _row(
                "paper-bayes-distinct", 3, success=False, picked_material="metal", invalid=2, command_lines=2
            ),
            _row("paper-bayes-distinct", 4, success=False, complete=False),
            _row("extended-random-indistinct", 1, success=False, picked_material="metal"),
            _row("extended-random-indistinct", 2, success=False, picked_material="metal"),
            _row("extended-random-indistinct", 3, success=False, picked_material=None, knocks=0, weighs=0),
        ]
    )


def test_scores_count_complete_episodes_only(index):
    bayes, random = score_settings(index, order=["paper-bayes-distinct", "extended-random-indistinct"])
    assert (bayes.episodes, bayes.complete, bayes.incomplete, bayes.successes) == (4, 3, 1, 2)
    assert bayes.success_rate == pytest.approx(2 / 3)
    assert (bayes.ci_low, bayes.ci_high) == pytest.approx(wilson_interval(2, 3))
    assert bayes.mean_rounds == pytest.approx(3.0)
    assert bayes.mean_actions == pytest.approx({"knock_on": 1.0, "touch": 0.0, "weigh": 1.0, "pick_up": 1.0})
    # 2 invalid lines of 2 + 4 + 2 command lines over the complete episodes (a substitute's action is
    # not a second command)
    assert bayes.invalid_command_rate == pytest.approx(2 / 8)
    assert bayes.end_reasons == {"error": 1, "picked": 3}
    assert random.success_rate == 0.0
    assert (bayes.protocol, random.protocol) == ("paper", "extended")


def test_the_invalid_rate_is_unknown_where_command_lines_were_not_counted(index):
    (bayes, _random) = score_settings(index.drop(columns=["command_lines"]), order=["paper-bayes-distinct"])
    assert bayes.invalid_commands == 2 and bayes.command_lines is None and bayes.invalid_command_rate is None
    older = index.astype({"command_lines": "Int64"})
    older.loc[0, "command_lines"] = pd.NA  # one episode recorded before the lines were counted
    assert score_settings(older, order=["paper-bayes-distinct"])[0].invalid_command_rate is None


def test_the_report_defines_the_invalid_rate_per_protocol(index):
    report = render_report(score_settings(index), failure_confusion(index), Baselines(None), "x", [])
    episodes = section(report, "Episodes per setting")
    assert "Invalid command rate: invalid lines ÷ command lines" in episodes
    assert "Under `paper` that is a line with ` robot.`" in episodes and "Under `extended`" in episodes
    bayes = next(line for line in episodes.splitlines() if line.startswith("| `paper-bayes-distinct` |"))
    assert "| 25.00% |" in bayes


def test_an_index_from_before_protocols_counts_as_extended(index):
    (bayes, _random) = score_settings(index.drop(columns=["protocol"]), order=["paper-bayes-distinct"])
    assert bayes.protocol == "extended"


def test_scores_follow_the_given_order(index):
    order = ["extended-random-indistinct", "paper-bayes-distinct"]
    assert [s.setting for s in score_settings(index, order=order)] == order


def test_failure_confusion_counts_what_was_picked_instead(index):
    confusion = failure_confusion(index)
    rows = {(r.setting, r.target_material, r.picked_material): r.episodes for r in confusion.itertuples()}
    assert rows == {
        ("paper-bayes-distinct", "glass", "metal"): 1,
        ("extended-random-indistinct", "glass", "metal"): 2,
        ("extended-random-indistinct", "glass", "nothing"): 1,
    }


def calibration() -> Calibration:
    materials = ["metal", "glass", "ceramic", "plastic", "fibre"]
    return Calibration(
        materials=materials,
        haptic_thresholds={},
        weight_bands=[],
        reference_impulse={},
        thud_level_db=-80.0,
        sample_rate=16000,
        weight_density={},
        touch_density={},
        sentences={
            # paper: knocks only (its touch and weight words are fixed by rule); extended: every
            # material its own touch phrase
            "paper": {"knock_on": {"distinct": {f"It is made of {m}.": {m: 4} for m in materials}}},
            "extended": {"touch": {"touch": {f"It feels {m}.": {m: 4} for m in materials}}},
        },
    )


def section(report: str, title_start: str) -> str:
    start = report.index(f"## {title_start}")
    end = report.find("\n## ", start + 3)
    return report[start : end if end > 0 else None]


def test_report_has_one_table_per_protocol_and_the_papers_rows_with_implied_counts(index):
    scores = score_settings(index)
    report = render_report(
        scores,
        failure_confusion(index),
        Baselines(sound_accuracy=SoundAccuracy(14 / 15, 0.8, 0.98, 14, 15)),
        "index.parquet",
        bits_rows(None),
    )
    paper = section(report, "Paper protocol")
    extended = section(report, "Extended protocol")
    davinci = next(line for line in paper.splitlines() if line.startswith("| paper: text-davinci-003 |"))
    assert "paper (reported)" in davinci and "(48/53 inferred)" in davinci
    assert "(17/30 inferred; also 34/60)" in davinci  # ambiguous: the interval of the fewest episodes
    low, high = wilson_interval(48, 53)
    assert f"90.57% [{100 * low:.1f}, {100 * high:.1f}]" in davinci
    ada = next(line for line in paper.splitlines() if line.startswith("| paper: text-ada-001 |"))
    assert (
        "(6/21 inferred; also 8/28, 10/35, 12/42, 14/49, 16/56)" in ada
        and "(4/21 inferred; also 8/42)" in ada
    )
    low, high = wilson_interval(6, 21)
    assert f"28.57% [{100 * low:.1f}, {100 * high:.1f}]" in ada
    assert "48/53 exceeds the 50 scenarios" in paper
    bayes = next(line for line in paper.splitlines() if line.startswith("| `bayes` |"))
    assert "ours, paper protocol" in bayes and "information limit" in bayes and "not an LLM" in bayes
    assert "66.67% [20.8, 93.9] (2/3)" in bayes and "text-davinci" not in bayes
    assert "| `bayes` |" not in extended and "paper: text-davinci-003" not in extended
    random = next(line for line in extended.splitlines() if line.startswith("| `random` |"))
    assert "ours, extended protocol" in random and "chance, executed" in random
    theory = next(line for line in paper.splitlines() if line.startswith("| sound-only"))
    # at p = 14/15 exactly (the paper's 89.18% was computed at p rounded to 93.33%)
    assert "89.19%" in theory and f"{100 * sound_only_success(0.9333):.2f}%" == "89.18%"
    assert "p on the test clips = 93.33% (14/15)" in theory
    low, high = sound_only_success(0.8), sound_only_success(0.98)
    assert f"[{100 * low:.1f}, {100 * high:.1f}]" in theory  # carried from the interval of p
    assert "| `extended-random-indistinct` | 3 / 3 | 0 |" in report
    assert "1 incomplete episode(s)" in report


def test_llm_rows_are_labelled_by_model(index):
    gguf = index.assign(setting="paper-gguf+grammar-distinct", agent="gguf+grammar", protocol="paper")
    report = render_report(
        score_settings(gguf), failure_confusion(gguf), Baselines(None), "x", bits_rows(None)
    )
    line = next(line for line in report.splitlines() if line.startswith("| `gguf+grammar` |"))
    assert "LLM: SmolLM2-135M-Instruct" in line and "grammar-constrained" in line


def test_bits_per_action_come_from_the_calibration_or_the_protocols_rules():
    rows = {row.label: row for row in bits_rows(calibration())}
    touch = rows["touch"]
    assert touch.by_protocol["paper"] == pytest.approx(1.71, abs=0.005)  # the code's phrases, by rule
    assert touch.by_protocol["extended"] == pytest.approx(np.log2(5))
    assert touch.word_model == pytest.approx(1.71, abs=0.005)
    assert rows["weigh"].word_model == pytest.approx(np.log2(5))
    assert rows["weigh"].by_protocol == {"paper": pytest.approx(np.log2(5)), "extended": None}
    assert rows["knock_on (distinct)"].word_model is None
    assert rows["knock_on (distinct)"].by_protocol["paper"] == pytest.approx(np.log2(5))
    report = render_report([], pd.DataFrame(), Baselines(None), "x", list(rows.values()))
    assert "| touch | 1.71 | 2.32 | 1.71 |" in report


def test_held_out_wording_rows_get_a_table_of_their_own_in_the_report_and_the_readme(index):
    from eval.readme import BEGIN, END, with_results

    frame = pd.concat(
        [index, pd.DataFrame([_row("paraphrased-finetuned-distinct", s, success=s < 3) for s in (1, 2, 3)])]
    )
    report = render_report(
        score_settings(frame), failure_confusion(frame), Baselines(None), "x", bits_rows(calibration())
    )
    titles = [line for line in report.splitlines() if line.startswith("## ")]
    assert titles[:3] == [
        "## Paper protocol: the authors' code, rule by rule",
        "## Extended protocol: the project's extension (not comparable with the paper's rows)",
        "## Held-out wording (paraphrased sentences, never trained on): an extension",
    ]
    held_out = section(report, "Held-out wording")
    assert "paraphrased sentences the fine-tuned agent never saw" in held_out
    finetuned = next(line for line in held_out.splitlines() if line.startswith("| `finetuned` |"))
    assert "ours, paraphrased protocol" in finetuned and "66.67% [20.8, 93.9] (2/3)" in finetuned
    assert "| `finetuned` |" not in section(report, "Extended protocol")
    bits = section(report, "Bits per action")
    assert "extended protocol (bits)" in bits and "paraphrased" not in bits  # the extended sentences reworded
    readme = with_results(f"## Results\n\n{BEGIN}\n{END}\n", report)
    assert "### Held-out wording (paraphrased sentences, never trained on)" in readme
    assert finetuned in readme


def test_only_the_official_prompt_as_completion_text_stands_beside_the_papers_rows(index):
    from eval.report import official_prompt_hash

    official = {"prompt_hash": official_prompt_hash()}
    rows = [
        {**_row("paper-gguf-distinct", 1, success=True), **official, "llm_mode": "completion"},
        {**_row("paper-openai:gpt-4o-mini-distinct", 1, success=True), **official, "llm_mode": "completion"},
        {**_row("paper-openai:gpt-4o-distinct", 1, success=True), **official, "llm_mode": "chat"},
        {**_row("paper-finetuned-distinct", 1, success=True), "prompt_hash": "f" * 64, "llm_mode": "chat"},
        {**_row("paper-bayes-distinct", 1, success=True), "prompt_hash": NO_PROMPT_HASH, "llm_mode": ""},
    ]
    frame = pd.DataFrame(rows)
    report = render_report(
        score_settings(frame), failure_confusion(frame), Baselines(None), "x", bits_rows(None)
    )
    paper = section(report, "Paper protocol")
    main, own = paper.split("### Under the paper's environment rules, in a set-up of our own")
    for agent in ("gguf", "openai:gpt-4o-mini", "bayes"):
        assert f"| `{agent}` |" in main and f"| `{agent}` |" not in own
    for agent in ("openai:gpt-4o", "finetuned"):
        assert f"| `{agent}` |" not in main and f"| `{agent}` |" in own
    chat = next(line for line in own.splitlines() if line.startswith("| `openai:gpt-4o` |"))
    assert "paper environment rules, own set-up" in chat and "official prompt, chat mode" in chat
    finetuned = next(line for line in own.splitlines() if line.startswith("| `finetuned` |"))
    assert "trained on our logs" in finetuned and finetuned.count("chat mode") == 1
    assert "not a reproduction of the paper's rows" in own
    sources = success_frame(score_settings(frame)).set_index("setting")["source"]
    assert (
        sources["paper-finetuned-distinct"] == sources["paper-openai:gpt-4o-distinct"] == "ours, own set-up"
    )
    assert sources["paper-openai:gpt-4o-mini-distinct"] == "ours"


def test_the_sound_rules_indistinct_cell_under_the_paper_protocol_is_labelled_our_extension():
    rows = [_row(f"{p}-sound_rule-{m}", 1, success=True) for p in ("paper", "extended") for m in MODES]
    frame = pd.DataFrame(rows)
    report = render_report(score_settings(frame), failure_confusion(frame), Baselines(None), "x", [])

    def cells(title: str) -> list[str]:
        line = next(row for row in section(report, title).splitlines() if row.startswith("| `sound_rule` |"))
        return line.split(" | ")[-2:]

    distinct, indistinct = cells("Paper protocol")
    assert "extension" not in distinct and indistinct.endswith("(1/1), our extension |")
    assert all("extension" not in cell for cell in cells("Extended protocol"))  # all of that table is


def test_success_plot_data_has_the_papers_rows_of_their_own(index):
    frame = success_frame(score_settings(index))
    paper = frame[frame["source"] == "paper (reported)"]
    assert set(paper["setting"]) == {
        "paper: text-davinci-003-distinct",
        "paper: text-davinci-003-indistinct",
        "paper: text-ada-001-distinct",
        "paper: text-ada-001-indistinct",
    }
    assert paper["episodes"].tolist() == [53, 30, 21, 21]
    ours = frame.set_index("setting")
    assert ours.loc["paper-bayes-distinct", "source"] == "information limit"
    assert ours.loc["extended-random-indistinct", "protocol"] == "extended"


def test_metrics_document_is_plain_json(index):
    document = metrics_document(
        score_settings(index), Baselines(sound_accuracy=None), bits_rows(calibration())
    )
    text = json.dumps(document, allow_nan=False)  # NaN would break `dvc metrics show`
    assert json.loads(text)["settings"]["paper-bayes-distinct"]["complete"] == 3
    assert document["settings"]["paper-bayes-distinct"]["protocol"] == "paper"
    assert document["baselines"]["sound_only_theory"] is None
    assert document["baselines"]["chance"] == pytest.approx(1 / 3, abs=1e-6)
    assert document["bits_per_action"]["touch"]["extended"] == pytest.approx(np.log2(5), abs=1e-6)


def test_index_without_a_needed_column_is_refused(index):
    with pytest.raises(ValueError, match=r"some/index.parquet lacks column\(s\) success"):
        check_index(index.drop(columns=["success"]), "some/index.parquet")


def test_readme_results_are_rebuilt_between_the_markers_only():
    from eval.readme import BEGIN, END, with_results

    readme = f"# Project\n\n## Results\n\nHow it was run.\n\n{BEGIN}\nold table\n{END}\n\nMore prose.\n"
    report = "# Results\n\nScored.\n\n## Paper protocol\n\n| a |\n"
    rebuilt = with_results(readme, report)
    assert "old table" not in rebuilt and "### Paper protocol" in rebuilt and "| a |" in rebuilt
    assert rebuilt.startswith("# Project\n\n## Results\n\nHow it was run.\n") and rebuilt.endswith(
        "More prose.\n"
    )
    assert "# Results\n\nScored" not in rebuilt
    with pytest.raises(ValueError, match="results:begin"):
        with_results("# no markers\n", report)


def test_every_finetuned_row_says_how_its_agent_was_trained(index):
    """From the agent folder's `trained_on`: demonstrator, episodes, protocols, objects, sound modes;
    an `hf:<dir>` row, whose folder may be another, keeps the generic label."""
    from eval.paper import fine_tuned_training

    trained_on = {
        "demonstrators": ["bayes"],
        "successful_only": True,
        "episodes": 812,
        "protocols": {"paper": 405, "extended": 407},
        "objects": {"2": 270, "3": 271, "4": 271},
        "sound_modes": {"distinct": 406, "indistinct": 406},
    }
    how = fine_tuned_training(trained_on)
    assert how == (
        "on the train split of 812 successful bayes demonstrations (protocols: paper 405, extended 407;"
        " 2, 3, 4 objects;"
        " sound modes: distinct, indistinct)"
    )
    assert fine_tuned_training({**trained_on, "rejected_lines": 91}) == (
        f"{how[:-1]}; 91 rejected lines, no loss on them)"
    )
    assert fine_tuned_training({**trained_on, "reworded_episodes": 300}) == (
        f"{how[:-1]}; the feedback of 300 re-worded)"
    )
    rows = [
        _row("paper-finetuned-distinct", 1, success=True),
        _row("extended-finetuned-distinct", 1, success=True),
        _row("paraphrased-finetuned-distinct", 1, success=True),
        _row("extended-hf:models/other-distinct", 1, success=True),
    ]
    frame = pd.DataFrame([{**row, "prompt_hash": "f" * 64} for row in rows])
    report = render_report(
        score_settings(frame), failure_confusion(frame), Baselines(None), "x", bits_rows(None), how
    )
    finetuned = [line for line in report.splitlines() if line.startswith("| `finetuned` |")]
    assert len(finetuned) == 3 and all(f"fine-tuned {how} (models/agent)" in line for line in finetuned)
    other = next(line for line in report.splitlines() if line.startswith("| `hf:models/other` |"))
    assert "fine-tuned on our bayes demonstrations (models/other)" in other


def test_an_index_holding_an_episode_twice_scores_it_once(index, tmp_path):
    twin = index.iloc[[0]].assign(complete=False, success=False)  # a cut copy of the first episode
    path = tmp_path / "episodes.parquet"
    pd.concat([twin, index], ignore_index=True).to_parquet(path)
    episodes, duplicates = load_episodes(path)
    pd.testing.assert_frame_equal(episodes, index)  # the complete recording is the one kept
    assert duplicates == [Duplicate("paper-bayes-distinct-s1", "row 0", "row 1")]
    bayes = score_settings(episodes, order=["paper-bayes-distinct"])[0]
    assert (bayes.setting, bayes.episodes, bayes.complete, bayes.successes) == (
        "paper-bayes-distinct",
        4,
        3,
        2,
    )
    report = render_report([bayes], failure_confusion(episodes), Baselines(None), str(path), [], duplicates=1)
    assert "1 recording(s) repeat the episode id of one already counted" in report
