"""The numbers the paper reports (its Table 2), as rows of their own, and what each of our agents is.

The paper says "50 randomly generated scenarios for each setting", but its rates imply other counts
of episodes (90.57% = 48/53, 56.67% = 17/30, 28.57% = 6/21, 19.05% = 4/21); the rows carry those
implied counts so that they get Wilson intervals like ours.
"""

from __future__ import annotations

from dataclasses import dataclass

PAPER_EPISODES_PER_SETTING = 50
PAPER_SOUND_ACCURACY = 14 / 15  # 93.33% on the paper's 15 test clips
PAPER_SOUND_ONLY = 0.8918  # 1/3·p + 2/3·p² at p = 93.33%, distinct sound only
PAPER_CHANCE = 1.0 / 3.0


@dataclass(frozen=True)
class PaperRow:
    """One LLM row of the paper's Table 2: successes / implied episodes per sound mode."""

    model: str
    counts: dict[str, tuple[int, int]]  # sound mode → (successes, implied episodes)


PAPER_ROWS: tuple[PaperRow, ...] = (
    PaperRow("text-davinci-003", {"distinct": (48, 53), "indistinct": (17, 30)}),
    PaperRow("text-ada-001", {"distinct": (6, 21), "indistinct": (4, 21)}),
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


def agent_label(agent: str) -> str:
    """What an agent spec is, in words: planners by their role, LLM rows by their model."""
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
    if kind in ("finetuned", "hf"):
        source = argument or "models/agent"
        return f"LLM: {GGUF_DEFAULT_MODEL} fine-tuned on our bayes demonstrations ({source}; an extension)"
    return agent
