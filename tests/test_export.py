"""`matcha export`: recorded episodes → chat-format training set (round trip, filters, determinism)."""

from __future__ import annotations

import json
from pathlib import Path
from types import SimpleNamespace

import pandas as pd
import pytest

from pipeline.agent.backends.chat_format import IGNORE, encode_conversation
from pipeline.agent.prompt import PromptTemplate
from pipeline.agent.transcript import Transcript
from pipeline.cli import main
from pipeline.episodes.episode import run_episode
from pipeline.episodes.runtime import EpisodeRuntime
from pipeline.episodes.spec import EpisodeSpec
from pipeline.export.conversation import (
    IncompleteEpisode,
    conversation_messages,
    read_conversation,
    transcript_of,
)
from pipeline.export.dataset import ExportFilter, collect, episode_files, read_jsonl, split_by_seed
from pipeline.params import ProtocolsParams, load_params
from pipeline.paths import PERCEPTION_CALIBRATION
from pipeline.record.reader import read_episode
from pipeline.record.writer import McapRecorder

REPO_ROOT = Path(__file__).resolve().parent.parent
SEEDS = tuple(range(100000, 100006))  # enough scenes for test_finetune's tiny fine-tune to learn commands


def chat_rules(name: str):
    from pipeline.protocols import protocol_rules

    return protocol_rules(name, ProtocolsParams()).chat


@pytest.fixture(scope="module")
def pipeline_root(request: pytest.FixtureRequest) -> Path:
    """A folder with the trained sound model and calibration: this checkout's, else a calibrated copy."""
    if (REPO_ROOT / PERCEPTION_CALIBRATION).is_file():
        return REPO_ROOT
    return request.getfixturevalue("calibrated_repo")


@pytest.fixture(scope="module")
def recorded(tmp_path_factory: pytest.TempPathFactory, pipeline_root: Path) -> Path:
    """Real bayes episodes (MuJoCo, perception, recorder) in both sound modes, one folder per setting."""
    folder = tmp_path_factory.mktemp("episodes")
    runtime = EpisodeRuntime(load_params(pipeline_root / "params.yaml"), render=False, root=pipeline_root)
    for mode in ("distinct", "indistinct"):
        for seed in SEEDS:
            spec = EpisodeSpec("bayes", mode, seed)
            (folder / spec.setting).mkdir(exist_ok=True)
            with McapRecorder(folder / spec.setting / f"{spec.episode_id}.mcap") as recorder:
                assert run_episode(spec, runtime, recorder).complete
    return folder


def test_round_trip_gives_the_recorded_conversation(recorded: Path, tmp_path: Path) -> None:
    out = tmp_path / "set"
    assert main(["export", str(recorded), "--out", str(out), "--val-fraction", "0"]) == 0
    exported = read_jsonl(out / "train.jsonl")
    files = episode_files([recorded])
    assert len(exported) == len(files) == 2 * len(SEEDS)
    for path, messages in zip(files, exported, strict=True):  # sorted by setting and seed, like the files
        turns = transcript_of(read_episode(path)).turns
        said = [m["content"] for m in messages if m["role"] == "assistant"]
        assert said == [t.text for t in turns if t.speaker in ("ai", "explanation")]  # as recorded
        heard = [line for m in messages if m["role"] == "user" for line in m["content"].split("\n")]
        assert heard == [f"Human: {t.text}" for t in turns if t.speaker not in ("ai", "explanation")]
        assert messages[0] == {"role": "system", "content": PromptTemplate.load("finetuned").text.strip()}
        assert messages[-1]["role"] == "assistant"  # the explanation closes the conversation
    twin = pd.read_parquet(out / "train.parquet")
    assert [json.loads(m) for m in twin["messages"]] == exported
    assert sorted(twin["sound_mode"].unique()) == ["distinct", "indistinct"]
    card = (out / "README.md").read_text()
    assert "paper-bayes-distinct" in card and "100000-100005" in card and "Protocol: paper" in card


def test_filters_and_split_by_seed(recorded: Path) -> None:
    template = PromptTemplate.load("finetuned")
    files = episode_files([recorded])
    distinct, _ = collect(
        files, template, ExportFilter(sound_modes=("distinct",)), chat_rules, progress=False
    )
    assert {c.setting for c in distinct} == {"paper-bayes-distinct"}
    assert {c.protocol for c in distinct} == {"paper"} and {c.objects for c in distinct} == {3}
    assert (
        collect(files, template, ExportFilter(protocols=("extended",)), chat_rules, progress=False)[0] == []
    )
    ranged, _ = collect(
        files, template, ExportFilter(seed_min=100001, seed_max=100001), chat_rules, progress=False
    )
    assert sorted(c.seed for c in ranged) == [100001, 100001]
    nobody, _ = collect(files, template, ExportFilter(agents=("random",)), chat_rules, progress=False)
    assert nobody == []
    everything, _ = collect(files, template, ExportFilter(), chat_rules, progress=False)
    splits = split_by_seed(everything, 0.3)
    assert {c.seed for c in splits["val"]} == {100004, 100005}  # both sound modes of a seed stay together
    assert {c.seed for c in splits["train"]} == {100000, 100001, 100002, 100003}


def test_exporting_twice_gives_identical_bytes(recorded: Path, tmp_path: Path) -> None:
    first, second = tmp_path / "a", tmp_path / "b"
    for out in (first, second):
        assert main(["export", str(recorded), "--out", str(out), "--successful-only"]) == 0
    names = sorted(p.name for p in first.iterdir())
    assert names == ["README.md", "dataset.json", "train.jsonl", "train.parquet", "val.jsonl", "val.parquet"]
    for name in names:
        assert (first / name).read_bytes() == (second / name).read_bytes(), name


def test_refuses_a_folder_it_did_not_write_and_skips_incomplete(recorded: Path, tmp_path: Path) -> None:
    foreign = tmp_path / "foreign"
    foreign.mkdir()
    (foreign / "notes.txt").write_text("mine")
    assert main(["export", str(recorded), "--out", str(foreign)]) == 2
    assert (foreign / "notes.txt").read_text() == "mine" and len(list(foreign.iterdir())) == 1
    cut = tmp_path / "cut"
    cut.mkdir()
    whole = next(recorded.rglob("*.mcap"))
    (cut / whole.name).write_bytes(whole.read_bytes()[: len(whole.read_bytes()) // 2])
    with pytest.raises(IncompleteEpisode, match="incomplete"):
        read_conversation(cut / whole.name, PromptTemplate.load("finetuned"), chat_rules)
    assert main(["export", str(cut), "--out", str(tmp_path / "none")]) == 1
    assert not (tmp_path / "none").exists()


def test_a_path_that_says_incomplete_never_makes_junk_an_incomplete_episode(
    recorded: Path, tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    folder = tmp_path / "incomplete"
    folder.mkdir()
    whole = next(recorded.rglob("*.mcap"))
    (folder / whole.name).write_bytes(whole.read_bytes())
    junk = folder / "junk.mcap"
    junk.write_bytes(b"not a recording at all")
    out = tmp_path / "set"
    assert main(["export", str(folder), "--out", str(out)]) == 2
    assert f"{junk} is not an MCAP file" in capsys.readouterr().err and not out.exists()


def test_skips_recordings_generate_moved_aside_or_is_writing(recorded: Path, tmp_path: Path) -> None:
    folder = tmp_path / "setting"
    originals = sorted((recorded / "paper-bayes-distinct").glob("*.mcap"))
    for hidden in (".superseded/20261215T000000Z", ".partial"):
        (folder / hidden).mkdir(parents=True)
        for path in originals:
            (folder / hidden / path.name).write_bytes(path.read_bytes())
    (folder / originals[0].name).write_bytes(originals[0].read_bytes())
    assert episode_files([folder]) == [folder / originals[0].name]


NAMES = ("yellow block on the left", "yellow block on the right")


def rejected_then_corrected() -> Transcript:
    """A scene line, a slip the strict rules reject, its correction, the pick and the explanation."""
    transcript = Transcript(instruction="pick up the glass block", names=NAMES)
    slip, fixed = (
        "glass? two > robot.weigh(yellow block)",
        "glass? two > robot.weigh(yellow block on the left)",
    )
    for speaker, text in [
        ("human", "scene"),
        ("ai", slip),
        ("system", "Invalid command: 'yellow block' is not an object in the scene."),
        ("ai", fixed),
        ("feedback", "It weighs 150g."),
        ("ai", "glass yes one > robot.pick_up(yellow block on the left)"),
        ("feedback", "It is in the container."),
        ("human", "Explain in one sentence why you picked up the yellow block on the left."),
        ("explanation", "It weighs as glass does."),
    ]:
        transcript.add(1, speaker, text, 0.0)
    return transcript


def rejected_messages(template: str) -> list[dict]:
    return conversation_messages(
        PromptTemplate.load(template), chat_rules("extended"), rejected_then_corrected()
    )


@pytest.mark.parametrize("template", ["finetuned", "matcha_5shot"])
def test_a_rejected_line_is_kept_with_weight_zero(template: str) -> None:
    """Only the line the loop rejected gets `"weight": 0`, also after a template's example lines."""
    messages = conversation_messages(
        PromptTemplate.load(template), chat_rules("extended"), rejected_then_corrected()
    )
    weighted = [m["content"] for m in messages if "weight" in m]
    assert weighted == ["glass? two > robot.weigh(yellow block)"]
    assert all(m["weight"] == 0 and m["role"] == "assistant" for m in messages if "weight" in m)
    assert sum(m["role"] == "assistant" and "weight" not in m for m in messages[-6:]) == 3


class CharacterTokenizer:
    """One token per character (a unit-test stand-in for SmolLM2's tokenizer)."""

    def __call__(self, text: str, add_special_tokens: bool = False) -> SimpleNamespace:
        return SimpleNamespace(input_ids=[ord(character) for character in text])


def test_a_fine_tune_learns_the_correction_not_the_rejected_line() -> None:
    messages = conversation_messages(
        PromptTemplate.load("finetuned"), chat_rules("extended"), rejected_then_corrected()
    )
    ids, labels = encode_conversation(CharacterTokenizer(), messages)
    learnt = "".join(chr(label) for label in labels if label != IGNORE)
    assert "robot.weigh(yellow block on the left)" in learnt and "weigh(yellow block)" not in learnt
    unweighted = [{key: value for key, value in m.items() if key != "weight"} for m in messages]
    _, all_labels = encode_conversation(CharacterTokenizer(), unweighted)
    assert "weigh(yellow block)" in "".join(chr(label) for label in all_labels if label != IGNORE)
    assert len(ids) == len(labels) == len(all_labels)
