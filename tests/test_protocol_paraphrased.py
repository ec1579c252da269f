"""The `paraphrased` protocol: held-out wording. Its table paraphrases every sentence the extended
protocol can say, in words no protocol says; its episodes are the extended ones reworded."""

from __future__ import annotations

import re
from functools import cache
from itertools import product
from pathlib import Path

import numpy as np
import pytest
import yaml
from test_perception_perceiver import (
    FixedClassifier,
    ThreeClipSounds,
    calibration,
    empty_trajectory,
    result,
    scene_object,
    touch_readings,
)

from benchmarks.common import every_skill_script
from eval.wording import wording_uses
from pipeline.agent.observers import EpisodeEvents
from pipeline.agent.planners.outcomes import vocabulary_sentences
from pipeline.agent.spec import build_agent, parse_agent_spec
from pipeline.cli import main
from pipeline.digests import file_sha256
from pipeline.episodes.episode import run_episode
from pipeline.episodes.runtime import EpisodeRuntime
from pipeline.episodes.spec import EpisodeSpec
from pipeline.params import (
    AgentParams,
    ExtendedProtocolParams,
    ParamsError,
    ParaphrasedProtocolParams,
    ProtocolsParams,
    load_params,
)
from pipeline.perception.measured import MeasuredSentences
from pipeline.perception.perceiver import Perceiver, PerceptionModels
from pipeline.perception.scene import observe_scene
from pipeline.perception.vocabulary import DESCRIPTIONS, NO_CLEAR_IMPACT
from pipeline.protocols import check_protocols, protocol_rules
from pipeline.protocols.extended import ExtendedChat, extended_sentences
from pipeline.protocols.paper import (
    EXPLAIN_WHY,
    KNOCK_FAILED,
    NO_SOUND_NAME,
    SOUND_ADJECTIVES,
    TOUCH_FAILED,
    WEIGH_FAILED,
    PaperSentences,
)
from pipeline.protocols.paraphrased import PARAPHRASES, Paraphrases
from pipeline.record.index import build_index
from pipeline.record.reader import read_episode
from pipeline.record.writer import McapRecorder
from pipeline.types import (
    EXPLORING_SKILLS,
    ClipPool,
    FailureKind,
    KnockReadings,
    Protocol,
    Skill,
    SkillResult,
    SoundMode,
    WeighReadings,
    WeightMode,
)

TABLE = Paraphrases.load()
REPO_ROOT = Path(__file__).resolve().parent.parent


def _result(skill: Skill, failure: FailureKind | None, in_container: bool | None = None) -> SkillResult:
    return SkillResult(skill, "obj0", failure, None, None, empty_trajectory(), [], in_container)


def test_the_sentences_enumerated_are_every_one_the_sentence_model_says():
    """`extended_sentences` (what a table is checked against) holds what the extended sentence model
    answers every kind of failure and pick, and the forms the planners enumerate for each skill."""
    said = set(extended_sentences())
    rules = MeasuredSentences()
    for skill, failure in product([*EXPLORING_SKILLS, Skill.PICK_UP], [None, *FailureKind]):
        assert rules.failure(_result(skill, failure)) in said
        assert rules.pick(_result(skill, failure, True)) in said
    assert {rules.pick(_result(Skill.PICK_UP, None, inside)) for inside in (True, False)} <= said
    for skill, mode in (("knock_on", "distinct"), ("knock_on", "indistinct"), ("touch", None)):
        assert set(vocabulary_sentences(skill, mode)) <= said
    assert (
        set(vocabulary_sentences("weigh", "adjective")) | set(vocabulary_sentences("weigh", "numeric"))
        <= said
    )


def paper_sentences() -> set[str]:
    """What the paper protocol says: its exact touch and weight phrases, knocks of every form, failures."""
    said = {s for tables in PaperSentences().exact_tables().values() for t in tables.values() for s in t}
    names = [*DESCRIPTIONS, NO_SOUND_NAME]
    adjectives = {w for words in SOUND_ADJECTIVES.values() for w in words}
    adjectives |= {w for words in DESCRIPTIONS.values() for w in words.sound}
    for (first, second), (p0, p1) in product(product(names, names), [(90, 5), (60, 30), (40, 30)]):
        said.add(PaperSentences.sound_sentence(SoundMode.DISTINCT, (first, p0, ""), (second, p1, "")))
    for (a, b), p0 in product(product(adjectives, adjectives), (60, 40)):
        said.add(PaperSentences.sound_sentence(SoundMode.INDISTINCT, ("", p0, a), ("", 100 - p0, b)))
    return said | {KNOCK_FAILED, TOUCH_FAILED, WEIGH_FAILED, EXPLAIN_WHY}


def test_every_sentence_the_extended_protocol_says_has_a_paraphrase_in_new_words():
    originals = set(extended_sentences())
    assert {"There is no obvious impact sound.", "It weighs 150g.", "The robot cannot reach it."} <= originals
    paraphrases = {original: TABLE.paraphrase(original) for original in originals}
    protocols_say = originals | paper_sentences()
    reused = {o: p for o, p in paraphrases.items() if p in protocols_say}
    assert not reused, reused
    assert len(set(paraphrases.values())) == len(originals)  # no two readings worded alike
    assert paraphrases["It weighs 150g."] == "The scale reads 150 grams."
    assert paraphrases["It is probably made of glass."] == "The knock sounds glassy."
    assert TABLE.paraphrase("It could be glass with a 55% chance, or metal with a 30% chance.") == (
        "The sound is ambiguous: glass (55%) or metal (30%)."
    )


def test_every_row_of_the_table_paraphrases_a_sentence_the_extended_protocol_says():
    originals = set(extended_sentences())
    for row in TABLE.rows:
        one_row = Paraphrases([row], PARAPHRASES)
        assert any(_has_paraphrase(one_row, sentence) for sentence in originals), row.original


def _has_paraphrase(table: Paraphrases, sentence: str) -> bool:
    try:
        table.paraphrase(sentence)
    except ValueError:
        return False
    return True


def test_a_sentence_without_a_paraphrase_is_an_error_naming_it_and_the_table():
    with pytest.raises(ValueError, match=r"no paraphrase of 'It hums\.' in .*paraphrases\.tsv"):
        TABLE.paraphrase("It hums.")
    with pytest.raises(ValueError, match="no paraphrase"):
        TABLE.paraphrase("It weighs twelve g.")  # a field stands for one word or number, not a phrase


def test_a_table_whose_rows_do_not_fit_is_refused(tmp_path: Path):
    table = tmp_path / "table.tsv"
    table.write_text("original\tparaphrase\nIt weighs {grams}g.\tThe scale reads {kilos} kg.\n")
    with pytest.raises(
        ValueError, match=re.escape("line 2: 'The scale reads {kilos} kg.' must carry the fields")
    ):
        Paraphrases.load(table)
    table.write_text("original\tparaphrase\nIt is hot.\tWarm.\nIt is hot.\tToasty.\n")
    with pytest.raises(
        ValueError, match=re.escape("line 3: more than one paraphrase of 'It is hot.' (line 2)")
    ):
        Paraphrases.load(table)
    table.write_text("original\tparaphrase\nIt is hot.\tWarm.\tToasty.\n")
    with pytest.raises(ValueError, match=re.escape("table.tsv line 2: 3 tab-separated fields, not 2")):
        Paraphrases.load(table)
    table.write_text("original\tparaphrase\nIt is hot.\t \n")
    with pytest.raises(ValueError, match=re.escape("table.tsv line 2: an empty original or paraphrase")):
        Paraphrases.load(table)
    table.write_text("sentence\tparaphrase\nIt is hot.\tWarm.\n")
    with pytest.raises(ValueError, match="the columns must be original, paraphrase"):
        Paraphrases.load(table)


def test_the_protocol_is_the_extended_one_labelled_as_held_out_wording():
    paraphrased = protocol_rules(Protocol.PARAPHRASED, ProtocolsParams())
    extended = protocol_rules(Protocol.EXTENDED, ProtocolsParams())
    assert paraphrased.name is Protocol.PARAPHRASED and isinstance(paraphrased.chat, ExtendedChat)
    assert (paraphrased.prompt_name, paraphrased.weight_mode) == (extended.prompt_name, extended.weight_mode)
    assert paraphrased.title.startswith("Held-out wording (paraphrased sentences, never trained on)")
    assert "the extended protocol with paraphrased sentences the fine-tuned agent never saw" in (
        paraphrased.summary
    )
    assert paraphrased.sentences.counted_tables == ()  # the calibration counts the extended wording


def test_the_fine_tuned_agent_never_trains_on_paraphrased_wording():
    params = load_params(REPO_ROOT / "params.yaml")
    assert Protocol.PARAPHRASED not in params.finetune.demo_protocols
    assert params.generate.agents.of(Protocol.PARAPHRASED) == ("finetuned",)


def test_planners_under_paraphrased_are_an_error(tmp_path: Path):
    path = tmp_path / "perception.json"
    calibration().save(path)
    setup = protocol_rules(Protocol.PARAPHRASED, ProtocolsParams()).agent_setup(AgentParams(), path)
    with pytest.raises(ValueError, match="run bayes and sound_rule under 'extended'"):
        build_agent(parse_agent_spec("bayes"), setup)
    with pytest.raises(ValueError, match="run bayes and sound_rule under 'extended'"):
        setup.materials_heard("The knock sounds glassy.")  # what sound_rule reads each knock by


@pytest.mark.parametrize("command", ["generate", "episode"])
@pytest.mark.parametrize("planner", ["bayes", "sound_rule", "random"])
def test_a_planner_under_paraphrased_is_refused_before_anything_runs(
    command: str, planner: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
):
    out = tmp_path / ("out" if command == "generate" else "episode.mcap")
    seed = ["--episodes", "1"] if command == "generate" else ["--seed", "1"]
    arguments = ["--agent", planner, "--protocol", "paraphrased", "--sound-mode", "distinct", *seed]
    status = main(["--params", str(REPO_ROOT / "params.yaml"), command, *arguments, "--out", str(out)])
    assert status == 2 and not out.exists()
    error = capsys.readouterr().err
    assert f"--agent {planner} under --protocol paraphrased" in error and "under 'extended'" in error


def perceivers(sound_mode: str, weight_mode: str, seed: int = 3) -> tuple[Perceiver, Perceiver]:
    """The extended and the paraphrased perceiver of one episode, on the same test doubles."""
    classifier = FixedClassifier({"glass": 0.5, "ceramic": 0.4, NO_CLEAR_IMPACT: 0.1})
    models = PerceptionModels(calibration(), classifier, ThreeClipSounds(), ClipPool.EVALUATION)
    params = ProtocolsParams(extended=ExtendedProtocolParams(weight_mode=WeightMode(weight_mode)))
    pair = []
    for protocol in (Protocol.EXTENDED, Protocol.PARAPHRASED):
        rules = protocol_rules(protocol, params)
        pair.append(
            Perceiver(models, rules.sentences, rules.description_context(seed, SoundMode(sound_mode)))
        )
    return pair[0], pair[1]


@pytest.mark.parametrize(
    ("sound_mode", "weight_mode"), [("distinct", "numeric"), ("indistinct", "adjective")]
)
def test_each_reading_is_the_extended_sentence_reworded(sound_mode: str, weight_mode: str):
    extended, paraphrased = perceivers(sound_mode, weight_mode)
    knock = KnockReadings(impact_speed=0.3, peak_force=5.0, contact_time=0.001, impulse=0.01, impact_time=0.1)
    results = [
        result("knock_on", knock, 1.0),
        result("knock_on", knock, 2.0),
        result("touch", touch_readings("glass")),
        result("weigh", WeighReadings(mass_g=148.4, lift_height=0.1)),
        _result(Skill.TOUCH, FailureKind.NOT_PRESSED),
        _result(Skill.PICK_UP, None, True),
    ]
    for material in ("glass", "fibre"):
        for skill_result in results:
            said = extended.describe(scene_object(material), skill_result)
            reworded = paraphrased.describe(scene_object(material), skill_result)
            assert reworded.text == TABLE.paraphrase(said.text) != said.text
            assert reworded.evidence == said.evidence and np.array_equal(
                reworded.audio if reworded.audio is not None else [],
                said.audio if said.audio is not None else [],
            )


@cache
def runtime() -> EpisodeRuntime:
    """One MuJoCo world for the episodes, its perception the test doubles (no trained model needed)."""
    episodes = EpisodeRuntime(load_params(REPO_ROOT / "params.yaml"), render=False, root=REPO_ROOT)
    classifier = FixedClassifier({"glass": 0.5, "ceramic": 0.4, NO_CLEAR_IMPACT: 0.1})
    episodes.models = PerceptionModels(calibration(), classifier, ThreeClipSounds(), ClipPool.EVALUATION)
    return episodes


def replay_script(folder: Path, seed: int) -> Path:
    """A replay script of the scene of `seed` that uses every skill (`every_skill_script`)."""
    scene, _ = observe_scene(runtime().world, seed)
    script = folder / f"lines-{seed}.txt"
    script.write_text("\n".join(every_skill_script(scene)) + "\n", encoding="utf-8")
    return script


def transcript(protocol: Protocol, seed: int, script: Path) -> list[tuple[str, str]]:
    """(speaker, text) of every turn of the replayed episode."""
    log = EpisodeEvents()
    outcome = run_episode(EpisodeSpec(f"replay:{script}", SoundMode.DISTINCT, seed, protocol), runtime(), log)
    assert outcome.complete, outcome.error
    return [(args[0].speaker, args[0].text) for name, args in log.events if name == "on_turn"]


def test_an_episode_under_paraphrased_is_the_extended_one_with_every_feedback_reworded(tmp_path: Path):
    seed = 1003
    script = replay_script(tmp_path, seed)
    extended = transcript(Protocol.EXTENDED, seed, script)
    paraphrased = transcript(Protocol.PARAPHRASED, seed, script)
    assert paraphrased == transcript(
        Protocol.PARAPHRASED, seed, script
    )  # the seed decides it, as under extended
    assert [speaker for speaker, _ in paraphrased] == [speaker for speaker, _ in extended]
    assert sum(speaker == "feedback" for speaker, _ in extended) == 4  # knock, touch, weigh, pick
    originals = set(extended_sentences())
    for (speaker, ours), (_, theirs) in zip(paraphrased, extended, strict=True):
        if speaker == "feedback":
            assert ours == TABLE.paraphrase(theirs) and ours not in originals
        else:
            assert ours == theirs  # the conversation's own lines stay the extended protocol's


TABLE_B = REPO_ROOT / "benchmarks" / "data" / "paraphrases_b.tsv"


def params_with_table(tmp_path: Path, table: Path) -> Path:
    """A copy of params.yaml whose `protocols.paraphrased.table` is `table`."""
    document = yaml.safe_load((REPO_ROOT / "params.yaml").read_text(encoding="utf-8"))
    document["protocols"]["paraphrased"]["table"] = str(table)
    path = tmp_path / "params.yaml"
    path.write_text(yaml.safe_dump(document), encoding="utf-8")
    return path


def test_the_table_is_a_parameter_whose_default_is_the_shipped_one():
    assert load_params(REPO_ROOT / "params.yaml").protocols.paraphrased.table == Path(
        "pipeline/protocols/paraphrases.tsv"
    )
    assert (REPO_ROOT / ProtocolsParams().paraphrased.table).resolve() == PARAPHRASES.resolve()
    check_protocols(load_params(REPO_ROOT / "params.yaml").protocols, "params.yaml")  # covers every sentence
    check_protocols(ProtocolsParams(paraphrased=ParaphrasedProtocolParams(TABLE_B)), "params.yaml")


@pytest.mark.parametrize(
    ("rows", "named"),
    [
        (
            lambda rows: [r for r in rows if not r.startswith("It feels soft.")],
            "no row paraphrases 'It feels soft.'",
        ),
        (
            lambda rows: [r.replace("{grams} grams", "{kilos} kilos") for r in rows],
            "line 35: 'On the balance: {kilos} kilos.' must carry the fields of 'It weighs {grams}g.'",
        ),
        (
            lambda rows: [r.replace("\t", " ", 1) if r.startswith("It feels hard.") else r for r in rows],
            "line 22: 1",
        ),
    ],
    ids=["a sentence lacking", "fields that do not match", "a line without its tab"],
)
def test_a_table_that_cannot_reword_every_sentence_is_refused_before_anything_runs(
    rows, named: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
):
    table = tmp_path / "theirs.tsv"
    table.write_text(
        "\n".join(rows(TABLE_B.read_text(encoding="utf-8").splitlines())) + "\n", encoding="utf-8"
    )
    params = params_with_table(tmp_path, table)
    out = tmp_path / "out"
    arguments = [
        "--agent",
        "finetuned",
        "--protocol",
        "paraphrased",
        "--sound-mode",
        "distinct",
        "--episodes",
        "1",
    ]
    assert main(["--params", str(params), "generate", *arguments, "--out", str(out)]) == 2
    assert not out.exists()
    error = capsys.readouterr().err
    assert f"{params}: protocols.paraphrased.table: {table}" in error and named in error
    with pytest.raises(ParamsError, match=re.escape(named)):
        check_protocols(load_params(params).protocols, str(params))


def test_a_missing_table_is_named():
    missing = ProtocolsParams(paraphrased=ParaphrasedProtocolParams(Path("nowhere/theirs.tsv")))
    with pytest.raises(
        ParamsError, match=re.escape("protocols.paraphrased.table: paraphrase table nowhere/")
    ):
        check_protocols(missing, "params.yaml")


def test_episodes_are_reworded_by_the_table_of_the_parameters_and_record_it(tmp_path: Path):
    seed = 1003
    script = replay_script(tmp_path, seed)
    extended = transcript(Protocol.EXTENDED, seed, script)
    params = load_params(params_with_table(tmp_path, TABLE_B))
    theirs = EpisodeRuntime(params, render=False, root=REPO_ROOT)
    theirs.models = runtime().models
    recording = tmp_path / "episodes" / "paraphrased-replay-distinct" / "episode.mcap"
    recording.parent.mkdir(parents=True)
    spec = EpisodeSpec(f"replay:{script}", SoundMode.DISTINCT, seed, Protocol.PARAPHRASED)
    with McapRecorder(recording) as recorder:
        assert run_episode(spec, theirs, recorder).complete
    record = read_episode(recording)
    table_b = Paraphrases.load(TABLE_B)
    heard = [t.text for t in record.turns if t.speaker == "feedback"]
    assert heard == [table_b.paraphrase(text) for speaker, text in extended if speaker == "feedback"]
    assert record.episode.wording_table == str(TABLE_B)
    assert record.episode.wording_table_sha256 == file_sha256(TABLE_B) == table_b.sha256
    episodes, _ = build_index(
        recording.parent.parent, tmp_path / "index" / "episodes.parquet", progress=False
    )
    assert sorted(episodes["feedback_said"][0]) == sorted(set(heard))
    (use,) = wording_uses(episodes)
    assert (use.table, use.rows, use.rows_said, use.sentences_said) == (str(TABLE_B), 42, 4, 4)
    assert use.sentence().startswith(f"Reworded by `{TABLE_B}` (sha256 `{table_b.sha256[:12]}…`)")
    assert "said 4 of its 42 sentences" in use.sentence()


def test_the_rows_said_are_found_back_from_the_paraphrases():
    said = [
        TABLE.paraphrase(s) for s in ("It weighs 7g.", "It weighs 300g.", "It feels soft.", "It sounds dull.")
    ]
    rows = TABLE.rows_said([*said, "Human: not a paraphrase"])
    assert sorted(
        TABLE.rows[i].original for i in range(len(TABLE.rows)) if TABLE.rows[i].line in rows
    ) == sorted(["It weighs {grams}g.", "It feels soft.", "It sounds dull."])
