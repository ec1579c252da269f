"""The numbers the paper reports (DESIGN.md §4, Table 2) and which of our agents each row answers."""

from __future__ import annotations

PAPER_EPISODES_PER_SETTING = 50
PAPER_SOUND_ACCURACY = 0.9333
PAPER_SOUND_ONLY = 0.8918
PAPER_CHANCE = 1.0 / 3.0
PAPER_SUCCESS: dict[str, dict[str, float]] = {
    "text-davinci-003": {"distinct": 0.9057, "indistinct": 0.5667},
    "text-ada-001": {"distinct": 0.2857, "indistinct": 0.1905},
}
SOUND_ONLY_ROW = "sound-only baseline"
CHANCE_ROW = "chance"
_BASE_COUNTERPARTS = {
    "bayes": "text-davinci-003",  # the strong agent: the number to beat
    "gguf": "text-ada-001",  # a small local LLM against the paper's small LLM
    "finetuned": "text-davinci-003",  # SmolLM2 fine-tuned on bayes demonstrations: the number to beat
    "sound_rule": SOUND_ONLY_ROW,
    "random": CHANCE_ROW,
}


def base_agent(agent: str) -> str:
    """The backend part of an agent spec: 'gguf+grammar' → 'gguf', 'gguf:/m.gguf' → 'gguf'."""
    return agent.split("+", 1)[0].split(":", 1)[0]


def paper_counterpart(agent: str) -> str | None:
    """The paper's row an agent spec is compared with, or None when the paper has no such row."""
    if agent.startswith("openai:"):
        model = agent.split(":", 1)[1].split("+", 1)[0]
        return model if model in PAPER_SUCCESS else None
    return _BASE_COUNTERPARTS.get(base_agent(agent))


def paper_success(row: str | None, sound_mode: str) -> float | None:
    """The paper's success rate for a row and sound mode, None where the paper has none."""
    if row is None:
        return None
    if row == CHANCE_ROW:
        return PAPER_CHANCE
    if row == SOUND_ONLY_ROW:
        return PAPER_SOUND_ONLY if sound_mode == "distinct" else None
    return PAPER_SUCCESS.get(row, {}).get(sound_mode)
