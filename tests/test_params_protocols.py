"""The protocol parameters: which agents run under which protocol, and each protocol's prompt."""

from __future__ import annotations

import pytest

from pipeline.params import ParamsError, load_params, params_from_mapping
from pipeline.types import Protocol, SoundMode

BASE = {"seed": 1, "audio": {"source": "clips", "test_source": "test-clips"}}


def test_agents_per_protocol_span_the_settings_in_params_order():
    params = params_from_mapping(
        {
            **BASE,
            "generate": {
                "agents": {"paper": ["bayes", "gguf"], "extended": ["random"], "paraphrased": ["finetuned"]},
                "sound_modes": ["distinct"],
            },
        }
    )
    assert params.generate.protocols == (Protocol.PAPER, Protocol.EXTENDED, Protocol.PARAPHRASED)
    assert params.generate.settings() == [
        (Protocol.PAPER, "bayes", SoundMode.DISTINCT),
        (Protocol.PAPER, "gguf", SoundMode.DISTINCT),
        (Protocol.EXTENDED, "random", SoundMode.DISTINCT),
        (Protocol.PARAPHRASED, "finetuned", SoundMode.DISTINCT),
    ]
    only_paper = params_from_mapping({**BASE, "generate": {"agents": {"extended": [], "paraphrased": []}}})
    assert only_paper.generate.protocols == (Protocol.PAPER,)
    held_out = params_from_mapping({**BASE, "generate": {"agents": {"paper": [], "extended": []}}})
    assert held_out.generate.settings()[0] == (Protocol.PARAPHRASED, "finetuned", SoundMode.DISTINCT)


def test_bad_protocol_agent_lists_name_the_key():
    with pytest.raises(ParamsError, match=r"generate\.agents\.ours is not a parameter"):
        params_from_mapping({**BASE, "generate": {"agents": {"ours": ["bayes"]}}})
    with pytest.raises(ParamsError, match=r"generate\.agents\.paper must not repeat an agent"):
        params_from_mapping({**BASE, "generate": {"agents": {"paper": ["bayes", "bayes"]}}})
    with pytest.raises(ParamsError, match=r"generate\.agents must be a mapping"):
        params_from_mapping({**BASE, "generate": {"agents": ["bayes"]}})


def test_each_protocol_has_its_prompt(repo_root):
    params = load_params(repo_root / "params.yaml")
    assert params.protocols.paper.prompt == "official"  # prompts.txt verbatim
    assert params.protocols.extended.prompt == "matcha_5shot"  # paraphrased reads protocols.extended too
    assert params.world.objects == 3


def test_the_paper_protocol_has_no_limits_to_set():
    with pytest.raises(ParamsError, match=r"protocols\.paper\.max_rounds is not a parameter"):
        params_from_mapping({**BASE, "protocols": {"paper": {"max_rounds": 20}}})
