"""The paper's words for each material (Table 1) and the extended protocol's sound sentences.

Adding a material means adding one entry to `DESCRIPTIONS`; the sound classifier's class names and
the world's material table use the same names.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from training.prediction import NO_CLEAR_IMPACT


@dataclass(frozen=True)
class MaterialWords:
    """Table 1 descriptions of one material, per modality."""

    sound: tuple[str, ...]
    haptics: tuple[str, ...]
    weight: tuple[str, ...]  # adjectives only; the numeric weight comes from the measurement
    weight_number: str  # the number Table 1 lists among the weight words ("300g")

    @property
    def paper_weight(self) -> tuple[str, ...]:
        """The weight list as the paper draws from it: the adjectives and the number."""
        return (*self.weight, self.weight_number)


DESCRIPTIONS: dict[str, MaterialWords] = {
    "metal": MaterialWords(
        sound=("resonant and echoing", "metallic", "ringing"),
        haptics=("hard and cold", "rigid, cold, and smooth"),
        weight=("heavy",),
        weight_number="300g",
    ),
    "glass": MaterialWords(
        sound=("tinkling", "tinkling and brittle"),
        haptics=("hard", "hard and smooth", "cold and smooth"),
        weight=("a little bit heavy",),
        weight_number="150g",
    ),
    "ceramic": MaterialWords(
        sound=("clinking and rattling", "rattling", "tinkling and brittle"),
        haptics=("hard", "tough"),
        weight=("average weight", "not too light nor not too heavy"),
        weight_number="100g",
    ),
    "plastic": MaterialWords(
        sound=("dull", "muffled"),
        haptics=("hard", "soft"),
        weight=("light",),
        weight_number="30g",
    ),
    "fibre": MaterialWords(
        sound=("muted", "silent"),
        haptics=("soft", "flexible"),
        weight=("lightweight", "underweight"),
        weight_number="10g",
    ),
}

# A knock that produced no clear impact is described with the words of the quietest material, the
# one without impact recordings.
NO_IMPACT_MATERIAL = "fibre"
NO_IMPACT_WORDS: tuple[str, ...] = DESCRIPTIONS[NO_IMPACT_MATERIAL].sound
NO_IMPACT_SENTENCE = "There is no obvious impact sound."


def words_for(material: str) -> MaterialWords:
    """Table 1 words of `material`; an unknown material is an error listing the known ones."""
    try:
        return DESCRIPTIONS[material]
    except KeyError:
        raise KeyError(f"unknown material {material!r}; known: {', '.join(DESCRIPTIONS)}") from None


def distinct_sound_sentence(probabilities: Mapping[str, float], confident_at: float = 0.6) -> str:
    """The extended protocol's 'distinct' sentence from classifier probabilities (or no clear impact).

    `probabilities` maps class name -> probability; the key `NO_CLEAR_IMPACT` with the largest
    value means the knock made no clear sound.
    """
    ranked = sorted(probabilities.items(), key=lambda item: item[1], reverse=True)
    if not ranked:
        raise ValueError("no class probabilities given")
    (best, p_best), *rest = ranked
    if best == NO_CLEAR_IMPACT:
        return NO_IMPACT_SENTENCE
    if p_best >= confident_at or not rest:
        return f"It is probably made of {best}."
    second, p_second = next(((m, p) for m, p in rest if m != NO_CLEAR_IMPACT), rest[0])
    return (
        f"It could be {best} with a {round(100 * p_best)}% chance, "
        f"or {second} with a {round(100 * p_second)}% chance."
    )


def indistinct_sound_sentence(material: str | None, rng: np.random.Generator) -> str:
    """The extended protocol's 'indistinct' sentence: one Table 1 adjective of the heard material."""
    words = NO_IMPACT_WORDS if material in (None, NO_CLEAR_IMPACT) else words_for(material).sound
    return f"It sounds {words[int(rng.integers(len(words)))]}."
