"""How often a second knock on an object changes what the agent is told, under each protocol.

    python -m benchmarks.reknock                      # the 64 train clips (out-of-fold models)
    python -m benchmarks.reknock --pool evaluation    # the release's test clips (final model)
    python -m benchmarks.reknock --scenes 20 --first-seed 5000

Every object of each scene is knocked twice in the MuJoCo world, as an agent repeating a knock
would, and both knocks are described as an episode of that seed describes them, with each
protocol's sentence model (`paper`: the object's one clip, a new crop of it each knock; `extended`:
a new recording each knock). By default the knocks play the held-out pool (the train clips, each
through the out-of-fold model that never trained on it, as calibration and demonstrations hear
them): the figure `bayes` rests on when it counts a repeated knock as no new evidence
(docs/protocols.md rule 22). `--pool evaluation` plays the test clips through the final model, as
evaluation episodes do: a measurement only, nothing may be chosen on it. Prints, per protocol and
sound mode, the share of second knocks whose classifier output (its probabilities), sentence, and
heard material (the material the sentence names, or whose adjectives it uses) differ from the
first knock's. Knocks that failed to reach the object are left out.
Reads the checkout's models; writes nothing.
"""

from __future__ import annotations

import argparse
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from pipeline.params import load_params
from pipeline.perception.perceiver import Perceiver, PerceptionModels
from pipeline.perception.scene import observe_scene
from pipeline.perception.sentences import DescriptionContext
from pipeline.protocols import protocol_rules
from pipeline.stats import wilson_interval
from pipeline.types import ClipPool, Feedback, Protocol, SceneObject, Skill, SkillResult, SoundMode
from pipeline.world.world import World

PROTOCOLS = (Protocol.PAPER, Protocol.EXTENDED)  # the protocols with sentence models of their own


@dataclass(frozen=True)
class KnockedTwice:
    """One object of a scene and its two knocks."""

    seed: int
    obj: SceneObject
    first: SkillResult
    second: SkillResult


MEASURES = ("classifier output", "sentence", "heard material")


@dataclass
class Changes:
    """Second knocks of one protocol and sound mode per material, and per measure how many of them
    changed it: the classifier's output (its probabilities), the sentence, the heard material."""

    knocks: Counter[str] = field(default_factory=Counter)
    changed: dict[str, Counter[str]] = field(default_factory=lambda: {m: Counter() for m in MEASURES})
    largest_shift: float = 0.0  # the largest change of one class's probability between two knocks

    def add(self, material: str, first: Feedback, second: Feedback, heard: Callable[[str], set[str]]) -> None:
        """One object's two knocks."""
        self.knocks[material] += 1
        outputs = [feedback.evidence.get("probabilities") or {} for feedback in (first, second)]
        self.changed["classifier output"][material] += outputs[0] != outputs[1]
        shifts = [abs(p - outputs[1].get(name, 0.0)) for name, p in outputs[0].items()]
        self.largest_shift = max(self.largest_shift, *shifts)
        self.changed["sentence"][material] += first.text != second.text
        self.changed["heard material"][material] += heard(first.text) != heard(second.text)

    def line(self, label: str) -> str:
        total = sum(self.knocks.values())
        parts = [f"{label}: {total} second knocks"]
        for name, changed in self.changed.items():
            count = sum(changed.values())
            low, high = wilson_interval(count, total)
            per_material = ", ".join(f"{m} {changed[m]}/{n}" for m, n in sorted(self.knocks.items()))
            parts.append(
                f"{name} changed {count}/{total} = {100 * count / total:.1f}%"
                f" [{100 * low:.1f}, {100 * high:.1f}] ({per_material})"
            )
        parts.append(f"largest change of a class probability {100 * self.largest_shift:.2f} points")
        return "; ".join(parts)


def knock_twice(root: Path, seeds: range) -> list[KnockedTwice]:
    """Every object of the scenes of `seeds`, knocked twice in a row (both knocks reached it)."""
    world = World(load_params(root / "params.yaml").world, render=False)
    knocked = []
    try:
        for seed in seeds:
            scene, _frame = observe_scene(world, seed)
            for obj in scene.objects:
                first = world.execute(Skill.KNOCK_ON, obj.object_id)
                second = world.execute(Skill.KNOCK_ON, obj.object_id)
                if first.motion_ok and second.motion_ok:
                    knocked.append(KnockedTwice(seed, obj, first, second))
    finally:
        world.close()
    return knocked


def count_changes(knocked: list[KnockedTwice], perceive: Callable[[int], Perceiver]) -> Changes:
    """How often the second knock changed what the first gave; `perceive(seed)` is the perceiver of
    the episode of that seed."""
    changes = Changes()
    for item in knocked:
        perceiver = perceive(item.seed)
        first, second = (perceiver.describe(item.obj, result) for result in (item.first, item.second))
        changes.add(item.obj.truth.material, first, second, perceiver.rules.materials_heard)
    return changes


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--root", type=Path, default=Path("."), help="checkout with the trained models")
    parser.add_argument("--scenes", type=int, help="scenes to knock in (default: generate.episodes)")
    parser.add_argument(
        "--first-seed", type=int, help="seed of the first scene (default: generate.first_seed)"
    )
    parser.add_argument(
        "--pool",
        type=ClipPool,
        choices=list(ClipPool),
        default=ClipPool.HELD_OUT,
        help="clips knocked: held_out (the 64 train clips through the out-of-fold models, what a "
        "design may rest on) or evaluation (the test clips through the final model: a measurement only)",
    )
    args = parser.parse_args(argv)
    params = load_params(args.root / "params.yaml")
    first_seed = params.generate.first_seed if args.first_seed is None else args.first_seed
    scenes = params.generate.episodes if args.scenes is None else args.scenes
    knocked = knock_twice(args.root, range(first_seed, first_seed + scenes))
    models = PerceptionModels.load(args.root, args.pool)
    last_seed = first_seed + scenes - 1
    print(
        f"{len(knocked)} objects knocked twice in {scenes} scenes (seeds {first_seed}-{last_seed}), "
        f"{args.pool} clips"
    )
    for protocol in PROTOCOLS:
        rules = protocol_rules(protocol, params.protocols)
        for mode in SoundMode:

            def perceive(seed: int, rules=rules, mode=mode) -> Perceiver:
                return Perceiver(models, rules.sentences, DescriptionContext(seed, mode, rules.weight_mode))

            print(count_changes(knocked, perceive).line(f"{protocol} {mode}"))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
