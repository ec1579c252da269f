"""The numbers the paper reports (its Table 2), as rows of their own, and what each of our agents is.

The paper says "50 randomly generated scenarios for each setting", but prints rates, not counts, and
its rates do not fit 50 episodes (90.57% needs 53). The counts are therefore inferred: every k/n
with IMPLIED_EPISODES[0] <= n <= IMPLIED_EPISODES[1] whose rate prints as the paper's. Where one
count fits (90.57% = 48/53) the row gets its Wilson interval; where several do (28.57% = 6/21,
8/28, ..., 16/56) the row shows the interval of the fewest episodes, the widest, and says so.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

PAPER_EPISODES_PER_SETTING = 50
IMPLIED_EPISODES = (20, 60)  # the episode counts an inferred count may have (the code's default run: 30)
PAPER_SOUND_ACCURACY = 14 / 15  # 93.33% on the paper's 15 test clips
PAPER_SOUND_ONLY = 0.8918  # 1/3·p + 2/3·p² at p = 93.33%, distinct sound only
PAPER_CHANCE = 1.0 / 3.0


def implied_counts(percent: float, episodes: tuple[int, int] = IMPLIED_EPISODES) -> list[tuple[int, int]]:
    """Every (successes, episodes) within `episodes` whose rate, to two decimals, is `percent`."""
    low, high = episodes
    return [(k, n) for n in range(low, high + 1) for k in range(n + 1) if round(100 * k / n, 2) == percent]


@dataclass(frozen=True)
class PaperRow:
    """One LLM row of the paper's Table 2: the printed success rate (percent) per sound mode."""

    model: str
    rates: dict[str, float]  # sound mode → the rate as printed, in percent

    def counts(self, mode: str) -> list[tuple[int, int]]:
        """The (successes, episodes) the printed rate of `mode` may come from, fewest episodes first."""
        return implied_counts(self.rates[mode]) if mode in self.rates else []


PAPER_ROWS: tuple[PaperRow, ...] = (
    PaperRow("text-davinci-003", {"distinct": 90.57, "indistinct": 56.67}),
    PaperRow("text-ada-001", {"distinct": 28.57, "indistinct": 19.05}),
)
SOUND_ONLY_ROW = "sound-only baseline"
CHANCE_ROW = "chance"
PLANNER_LABELS = {
    "bayes": "information limit: Bayes-optimal planner over calibrated likelihoods (not an LLM)",
    "sound_rule": "the paper's sound-only rule, executed",
    "random": "chance, executed (random commands, then a random pick)",
}
GGUF_DEFAULT_MODEL = "SmolLM2-135M-Instruct"


def base_agent(agent: str) -> str:
    """The backend part of an agent spec: 'gguf+grammar' → 'gguf', 'gguf:/m.gguf' → 'gguf'."""
    return agent.split("+", 1)[0].split(":", 1)[0]


def fine_tuned_training(trained_on: dict[str, Any]) -> str:
    """How a fine-tuned agent was trained, in words, from its manifest's `trained_on` entry (which
    counts the training set's train and validation episodes): 'on the train split of 812 successful
    bayes demonstrations (protocols: paper 405, extended 407; 2, 3, 4 objects; ...; 91 rejected
    lines, no loss on them)'."""
    kind = "successful " if trained_on.get("successful_only") else ""
    protocols = ", ".join(f"{name} {count}" for name, count in trained_on["protocols"].items())
    objects = ", ".join(trained_on["objects"])
    rejected = trained_on.get("rejected_lines", 0)
    rejected_note = f"; {rejected} rejected lines, no loss on them" if rejected else ""
    reworded = trained_on.get("reworded_episodes", 0)
    reworded_note = f"; the feedback of {reworded} re-worded" if reworded else ""
    return (
        f"on the train split of {trained_on['episodes']} {kind}{'/'.join(trained_on['demonstrators'])}"
        " demonstrations"
        f" (protocols: {protocols}; {objects} objects; sound modes: {', '.join(trained_on['sound_modes'])}"
        f"{rejected_note}{reworded_note})"
    )


def agent_label(agent: str, fine_tuned: str | None = None) -> str:
    """What an agent spec is, in words: planners by their role, LLM rows by their model.
    `fine_tuned` says how the `finetuned` agent (models/agent) was trained (`fine_tuned_training`)."""
    kind = base_agent(agent)
    if kind in PLANNER_LABELS:
        return PLANNER_LABELS[kind]
    argument = agent.split("+", 1)[0].partition(":")[2]
    grammar = ", grammar-constrained" if agent.endswith("+grammar") else ""
    if kind == "gguf":
        model = argument.rsplit("/", 1)[-1] if argument else GGUF_DEFAULT_MODEL
        return f"LLM: {model} (local, llama.cpp{grammar})"
    if kind == "openai":
        return f"LLM: {argument} (OpenAI-compatible server{grammar})"
    if kind == "replay":
        return f"replayed lines from {argument}"
    if kind == "external":
        return f"external agent: {argument} (its own loop, recorded through the Gymnasium environment)"
    if kind in ("finetuned", "hf"):
        source = argument or "models/agent"
        how = fine_tuned if kind == "finetuned" and fine_tuned else "on our bayes demonstrations"
        return f"LLM: {GGUF_DEFAULT_MODEL} fine-tuned {how} ({source}): trained on our logs; own chat prompt"
    return agent
