"""The `paper` protocol: what the authors' code does, rule by rule, in one module to read beside it.

Reference: github.com/xf-zhao/Matcha-agent at commit 4b198ba531136ef0adeaca3c3ac94b2a732dafd1
(Apache-2.0). `managers.py` holds the chat loop (lines, command reading, invalid targets, the forced
pick, the sound/touch/weight sentences), `main.py` the round limit and the engine settings,
`NICOL/rlbench_tasks/knocking.py` the materials with their phrases and clips, and
`Sound/sound_module.py` the adjectives and the crop a knock is classified on. docs/protocols.md
has the conformance table: each rule, the reference file and line, and the test that pins it.

What is ours and not the code's: the world (MuJoCo instead of CoppeliaSim/RLBench), the vision
module that names the objects, and the sound classifier; the protocol is what the code does with
their outputs. Where the code would crash (a line with ` robot.` but no `(`, the `ask_human`
skill), the behaviour chosen here is listed in the conformance table as a deviation.
"""

from __future__ import annotations

import re
import zlib
from collections.abc import Mapping, Sequence

import numpy as np

from pipeline.agent.grammar import Command
from pipeline.agent.rules import ChatLimits, Decoding, Resolution
from pipeline.agent.transcript import Transcript
from pipeline.perception.calibration import Calibration
from pipeline.perception.sentences import CountedTable, DescriptionContext, SentenceTable, assigned
from pipeline.perception.sound import ImpactClip, ImpactSounds
from pipeline.perception.vocabulary import DESCRIPTIONS, words_for
from pipeline.types import (
    KnockReadings,
    PaperSoundWords,
    Protocol,
    SceneObject,
    Skill,
    SkillResult,
    SoundMode,
    TouchReadings,
    Turn,
    WeighReadings,
)
from training.prediction import NO_CLEAR_IMPACT, SoundPrediction

# ---- main.py and managers.py LLM: limits and decoding ----------------------------------------
MAX_ROUNDS = 15  # main.py: --rounds 15
ACTION_TOLERANCE = 5  # managers.py: Agent(action_tolerance=5)
ACTION_TOKENS = 16  # LLM.feed: "For actions, use small tokens."
EXPLAIN_TOKENS = 128  # LLM.feed when "explain" is in the episode's prompt (main.py: --max_tokens 128)
TEMPERATURE = 0.0  # main.py passes temperature=int(args.temperature): int(0.7) == 0
OFFICIAL_PROMPT = "official"  # prompts.txt verbatim (pipeline/agent/prompts/official.txt)

# ---- managers.py: lines --------------------------------------------------------------------
HUMAN = "Human:"
AI = "AI:"
EXPLAIN_WHY = "Explain why."  # Agent.pick_up: the reply to every pick
ACTION_INDICATOR = " robot."  # Agent.action_indicator (note the space)
LINE_END = "\n"  # LLM.feed: the command is the completion's first line and a newline

# ---- managers.py Agent.execute: skill names ---------------------------------------------------
OFFICIAL_SKILLS = ("ask_human", "knock_on", "touch", "pick_up", "weigh")  # managers.py SKILLS
SKILL_ALIASES: dict[str, Skill] = {
    **dict.fromkeys(("knockon", "knock on", "knock up", "knock_up", r"knock\_on"), Skill.KNOCK_ON),
    **dict.fromkeys(("pickup", "pick up", "pick on", "pick_up", r"pick\_up"), Skill.PICK_UP),
    **dict.fromkeys(("touchon", "touch_on", "touch up", "touch_up", r"touch\_on"), Skill.TOUCH),
    **dict.fromkeys(("weighon", "weigh_up", "weigh up", "weigh_on", r"weigh\_on"), Skill.WEIGH),
}

# ---- managers.py Assistant: sentences ------------------------------------------------------
CERTAIN_ABOVE = 85  # "It is made of X." when int(100 p) > 85
PROBABLE_ABOVE = 50  # "It is probably made of X." when > 50; indistinct: one adjective when > 50
UNCERTAIN = "The material cannot be certainly confirmed according to the impact sound."
KNOCK_FAILED = "The robot is currently not able to knock on the targeted object."
TOUCH_FAILED = "Cannot touch it."
WEIGH_FAILED = "Not able to weigh it now."

# ---- Sound/sound_module.py -------------------------------------------------------------------
SOUND_ADJECTIVES: dict[str, tuple[str, ...]] = {  # ADJECTIVES
    "metal": ("resonant and echoing", "metallic", "ringing"),
    "glass": ("tinkling",),
    "ceramic": ("clinking and rattling", "rattling"),
    "plastic": ("dull", "muffled"),
    "fibre": ("muted", "silent"),
}
NO_SOUND_MATERIAL = "fibre"  # the class of a clip without an impact (and of objects without recordings)
NO_SOUND_NAME = "unknown material becasue there is no obvious impact sound"  # inference(), typo included
CROP_SECONDS = 1.0  # adjust_audio_length: num_samples = SAMPLERATE * 1
CROP_START_SHARE = 10  # ... from a random index in [0, len // 10]


def _verb(skill: str) -> str:
    return skill.replace("_", " ")


class PaperCommands:
    """`managers.py` Agent.execute: nothing is rejected.

    A line without ` robot.` is passed over: no command, no reply (the code's description is "";
    the "go on." of `Agent.explain` lands in the explanation that `main.py` discards), a round used
    up, nothing counted. Otherwise the line with its newline is read: the text after the first
    ` robot.` up to `(` is the skill (aliases mapped, anything else becomes `knock_on`, not counted)
    and the text up to `)` the target, matched exactly; without a `)` the target keeps the line's
    newline and matches no name. A target not in the scene is replaced
    by a random object and counted invalid ("Invalid target. Randomly <skill> the <object> instead.");
    once 5 were counted, the next command line becomes a pick_up of the object it names (a random one
    if that name is invalid too): "Too many invalid actions. Randomly pick up the <object> instead."
    The code's "Too many duplicated actions." rule cannot fire before that one (it needs a sixth
    identical invalid-target reply; the sixth invalid line is already forced), so it is not kept.
    """

    def __init__(self, seed: int) -> None:
        self.rng = np.random.default_rng([int(seed), zlib.crc32(b"paper-commands")])

    def resolve(self, line: str, names: Sequence[str], invalid_so_far: int) -> Resolution:
        if ACTION_INDICATOR not in line:
            return Resolution(None, False)
        command = (line + LINE_END).replace("[", "(").replace("]", ")")
        skill_text, *rest = command.split(ACTION_INDICATOR)[1].split("(")
        # without "(" the code raises IndexError (a deviation: an invalid target of the named skill)
        skill = official_skill(skill_text.removesuffix(LINE_END).lower())
        target = rest[0].split(")")[0] if rest else None
        valid = target in names
        chosen = str(target) if valid else names[int(self.rng.integers(len(names)))]
        if invalid_so_far >= ACTION_TOLERANCE:
            note = f"Too many invalid actions. Randomly pick up the {chosen} instead."
            return Resolution(Command(Skill.PICK_UP, chosen), False, note=note, forced=True)
        if not valid:
            note = f"Invalid target. Randomly {_verb(skill)} the {chosen} instead."
            return Resolution(Command(skill, chosen), True, note=note)
        return Resolution(Command(skill, chosen), False)


def official_skill(text: str) -> Skill:
    """The skill the code runs for the (lower-cased) text between ` robot.` and `(`."""
    if text in OFFICIAL_SKILLS and text != "ask_human":  # ask_human crashes the code (a deviation)
        return Skill(text)
    return SKILL_ALIASES.get(text, Skill.KNOCK_ON)


class PaperChat:
    """`main.py` and `managers.py`: the lines of the completion prompt, limits and decoding.

    The prompt is prompts.txt, a newline, then the episode: `Human: "<instruction>" in the scene
    that contains [<objects>].` and a newline; each agent line as the model wrote it (its first
    line) and a newline; each reply `Human: <sentence>` and a newline with `AI:`. A pick is answered
    "Explain why." and the agent's next line is its explanation; at the round limit the agent is
    asked for one more line without a question.
    """

    name = Protocol.PAPER
    limits = ChatLimits(MAX_ROUNDS, ACTION_TOLERANCE)  # nothing is rejected: only the rounds end it

    def scene_text(self, instruction: str, names: Sequence[str]) -> str:
        return f'"{instruction}" in the scene that contains [{", ".join(names)}].'

    def commands(self, seed: int) -> PaperCommands:
        return PaperCommands(seed)

    def closing_question(self, picked: str | None) -> str | None:
        return None

    def answer_line(self, completion: str) -> str:
        return completion.split("\n")[0]

    def decoding(self, transcript: Transcript, explaining: bool) -> Decoding:
        explain = "explain" in self.episode_text(transcript).lower()
        return Decoding(EXPLAIN_TOKENS if explain else ACTION_TOKENS, TEMPERATURE)

    def turn_line(self, turn: Turn) -> str:
        return turn.text if turn.speaker in ("ai", "explanation") else f"{HUMAN} {turn.text}"

    def episode_text(self, transcript: Transcript) -> str:
        """The episode's part of the prompt, as the code concatenates it."""
        parts = []
        for turn in transcript.turns:
            if turn.speaker in ("ai", "explanation"):
                parts.append(f"{turn.text}\n")
            elif turn.round == 0:
                parts.append(f"{HUMAN} {turn.text}\n")
            else:
                parts.append(f"{HUMAN} {turn.text}\n{AI}")
        return "".join(parts)

    def completion_prompt(self, template_text: str, transcript: Transcript) -> str:
        return template_text + "\n" + self.episode_text(transcript)


# ---- sentences -------------------------------------------------------------------------------
def ranked_classes(prediction: SoundPrediction) -> list[tuple[str, float]]:
    """The classifier's classes by probability, highest first (ties in class order); our "no clear
    impact" is the code's fibre class."""
    classes = [
        (NO_SOUND_MATERIAL if name == NO_CLEAR_IMPACT else name, float(p))
        for name, p in prediction.probabilities.items()
    ]
    order = sorted(range(len(classes)), key=lambda i: (-classes[i][1], i))
    return [classes[i] for i in order]


def percent(probability: float) -> int:
    """`int(p * 100)`: the code truncates before comparing and printing."""
    return int(probability * 100)


class PaperSentences:
    """`managers.py` Assistant, `knocking.py` and `sound_module.py`: what each skill is called.

    Touch and weight: one phrase of the object's true material per modality, drawn once per object
    and episode (`knocking.py` init_episode; the words are Table 1's, `pipeline.perception.vocabulary`).
    Knock: one recording of the material per object and episode; each knock classifies a random
    one-second crop of it starting in its first tenth, and the top two classes, truncated to whole
    percent, give the sentence. An object without recordings is fibre for certain.
    """

    counted_tables = (
        CountedTable(Skill.KNOCK_ON, "distinct", SoundMode.DISTINCT, "table1"),
        CountedTable(Skill.KNOCK_ON, "indistinct", SoundMode.INDISTINCT, "table1"),
    )
    # phrases fixed per object; a knock re-crops the object's one clip, which our classifier hears
    # the same (benchmarks/reknock.py: no heard material changed; docs/protocols.md rule 22)
    repeatable: frozenset[Skill] = frozenset()

    def __init__(self, sound_words: PaperSoundWords = PaperSoundWords.OFFICIAL) -> None:
        self.sound_words = PaperSoundWords(sound_words)

    def adjectives(self, material: str) -> tuple[str, ...]:
        """The indistinct adjectives of `material` (the code's, or Table 1's with `table1`)."""
        if self.sound_words is PaperSoundWords.TABLE1:
            return words_for(material).sound
        return SOUND_ADJECTIVES[material]

    def clip(
        self,
        obj: SceneObject,
        readings: KnockReadings,
        sounds: ImpactSounds,
        calibration: Calibration,
        context: DescriptionContext,
        rng: np.random.Generator,
    ) -> ImpactClip:
        recordings = sounds.recordings(obj.truth.material)
        if not recordings:
            return sounds.thud(1.0, rng)  # heard by nobody: the sentence is fibre for certain
        clip_id = assigned(context.seed, obj, "sound", recordings)
        audio = sounds.audio(clip_id)
        start = int(rng.integers(audio.size // CROP_START_SHARE + 1))
        crop = np.zeros(round(CROP_SECONDS * sounds.sample_rate), dtype=np.float32)
        piece = audio[start : start + crop.size]
        crop[: piece.size] = piece
        return ImpactClip(crop, sounds.sample_rate, clip_id, 1.0, start / sounds.sample_rate)

    def sound(
        self,
        obj: SceneObject,
        clip: ImpactClip,
        prediction: SoundPrediction,
        context: DescriptionContext,
        rng: np.random.Generator,
    ) -> str:
        if clip.clip_id is None:  # inference("None"): ("fibre", "plastic") at (1.0, 0.0), not renamed
            (first, p0), (second, p1) = (NO_SOUND_MATERIAL, 1.0), ("plastic", 0.0)
            name0, name1 = first, second
        else:
            (first, p0), (second, p1) = ranked_classes(prediction)[:2]
            name0, name1 = (NO_SOUND_NAME if m == NO_SOUND_MATERIAL else m for m in (first, second))
        adjective0 = self._draw(self.adjectives(first), rng)
        adjective1 = self._draw(self.adjectives(second), rng)
        return self.sound_sentence(
            context.sound_mode, (name0, percent(p0), adjective0), (name1, percent(p1), adjective1)
        )

    @staticmethod
    def _draw(options: tuple[str, ...], rng: np.random.Generator) -> str:
        return options[int(rng.integers(len(options)))]

    @staticmethod
    def sound_sentence(mode: SoundMode, first: tuple[str, int, str], second: tuple[str, int, str]) -> str:
        """Assistant.sound: (name, whole percent, adjective) of the top two classes → the sentence."""
        (name0, p0, adjective0), (name1, p1, adjective1) = first, second
        if mode is SoundMode.INDISTINCT:
            if p0 > PROBABLE_ABOVE:
                return f"It sounds {adjective0}."
            return f"It sounds {adjective0} mostly and also a little bit {adjective1}."
        if p0 > CERTAIN_ABOVE:
            return f"It is made of {name0}."
        if p0 > PROBABLE_ABOVE:
            return f"It is probably made of {name0}."
        return f"{UNCERTAIN} It could be {name0} with a {p0}% chance, or {name1} with a {p1}% chance."

    def touch(
        self,
        obj: SceneObject,
        readings: TouchReadings,
        calibration: Calibration,
        context: DescriptionContext,
        rng: np.random.Generator,
    ) -> str:
        return f"It feels {assigned(context.seed, obj, 'haptics', words_for(obj.truth.material).haptics)}."

    def weight(
        self,
        obj: SceneObject,
        readings: WeighReadings,
        calibration: Calibration,
        context: DescriptionContext,
        rng: np.random.Generator,
    ) -> str:
        return (
            f"It weighs {assigned(context.seed, obj, 'weight', words_for(obj.truth.material).paper_weight)}."
        )

    def failure(self, result: SkillResult) -> str:
        return {Skill.KNOCK_ON: KNOCK_FAILED, Skill.TOUCH: TOUCH_FAILED, Skill.WEIGH: WEIGH_FAILED}.get(
            result.skill, EXPLAIN_WHY
        )

    def pick(self, result: SkillResult) -> str:
        return EXPLAIN_WHY

    def exact_tables(self) -> dict[str, dict[str, SentenceTable]]:
        """Touch and weight: each phrase of a material's list is drawn with equal chance."""
        return {
            Skill.TOUCH: {"touch": _uniform_phrases("It feels {}.", lambda m: words_for(m).haptics)},
            Skill.WEIGH: {"table1": _uniform_phrases("It weighs {}.", lambda m: words_for(m).paper_weight)},
        }

    def materials_heard(self, sentence: str) -> set[str]:
        """The material the sentence names first (distinct) or whose adjectives hold its first
        adjective (indistinct); the code's name for no impact sound is fibre."""
        text = " ".join(sentence.split())
        named = _NAMED.search(text)
        if named:
            name = named["material"]
            return {NO_SOUND_MATERIAL if name == NO_SOUND_NAME else name}
        sounds = _SOUNDS.match(text)
        if sounds is None:
            return set()
        return {m for m in DESCRIPTIONS if sounds["adjective"] in self.adjectives(m)}


_NAMED = re.compile(
    r"(?:It is (?:probably )?made of|It could be) (?P<material>.+?)(?: with a \d+% chance|\.$)"
)
_SOUNDS = re.compile(r"^It sounds (?P<adjective>.+?)(?: mostly and also a little bit .+)?\.$")


def _uniform_phrases(form: str, phrases_of) -> dict[str, Mapping[str, float]]:
    table: dict[str, dict[str, float]] = {}
    for material in DESCRIPTIONS:
        phrases = phrases_of(material)
        for phrase in phrases:
            row = table.setdefault(form.format(phrase), {})
            row[material] = row.get(material, 0.0) + 1.0 / len(phrases)
    return table
