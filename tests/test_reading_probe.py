"""`benchmarks/reading_probe.py`: what it trains on, what it holds out, and that its probe and its
states are what they say."""

from __future__ import annotations

import pytest
import torch

from benchmarks.reading_probe import (
    TABLES,
    fit_probe,
    held_out_items,
    materials_named,
    mean_states,
    probed_sentences,
    training_items,
)
from pipeline.export.wording import SurfaceForms
from pipeline.protocols.paraphrased import Paraphrases


def test_a_sentence_is_labelled_by_the_materials_its_table_1_word_names():
    assert materials_named("It weighs average weight.") == "ceramic"
    assert materials_named("It feels hard.") == "glass+ceramic+plastic"
    assert materials_named("It sounds tinkling and brittle.") == "glass+ceramic"
    assert materials_named("It weighs 150g.") == ""  # a number is no Table 1 word
    assert materials_named("It is probably made of glass.") == ""  # names the material outright


def test_the_probe_trains_on_the_forms_and_reads_each_tables_paraphrases_of_the_same_sentences():
    forms, kinds = SurfaceForms.load(), probed_sentences()
    assert {kind: len(sentences) for kind, sentences in kinds.items()} == {
        "It sounds": 11,
        "It feels": 8,
        "It weighs": 7,
    }
    for sentences in kinds.values():
        train = training_items(sentences, forms)
        assert len(train) > 20 * len(sentences)
        for path in TABLES:
            held_out = held_out_items(sentences, Paraphrases.load(path))
            assert [item.label for item in held_out] == [materials_named(s) for s in sentences]
            assert not {item.text for item in held_out} & {item.text for item in train}


def test_the_probe_separates_classes_by_their_features_and_reads_new_rows_of_them():
    generator = torch.Generator().manual_seed(0)
    centres = torch.randn(3, 8, generator=generator) * 4
    labels = [name for name in ("a", "b", "c") for _ in range(30)]
    rows = centres.repeat_interleave(30, 0) + torch.randn(90, 8, generator=generator)
    probe = fit_probe(rows, labels)
    assert probe.classes == ("a", "b", "c")
    new = centres + 0.5 * torch.randn(3, 8, generator=generator)
    assert probe.predict(new) == ["a", "b", "c"]
    swapped = fit_probe(rows, [{"a": "b", "b": "a", "c": "c"}[label] for label in labels])
    assert swapped.predict(new) == ["b", "a", "c"]


class CharacterTokenizer:
    """Each character one token (id = its code point mod 100), padded on the side `padding_side` says."""

    padding_side = "left"

    def __call__(self, texts, return_tensors, padding):
        ids = [[ord(c) % 100 for c in text] for text in texts]
        width = max(map(len, ids))
        pad = [width - len(row) for row in ids]
        right = self.padding_side == "right"
        input_ids = [row + [0] * p if right else [0] * p + row for row, p in zip(ids, pad, strict=True)]
        mask = [
            [1] * len(row) + [0] * p if right else [0] * p + [1] * len(row)
            for row, p in zip(ids, pad, strict=True)
        ]
        return {"input_ids": torch.tensor(input_ids), "attention_mask": torch.tensor(mask)}


def test_a_texts_mean_states_leave_out_the_padding_its_batch_gave_it():
    from transformers import LlamaConfig, LlamaForCausalLM

    torch.manual_seed(0)
    config = LlamaConfig(
        vocab_size=100, hidden_size=16, intermediate_size=32, num_hidden_layers=2, num_attention_heads=2
    )
    model = LlamaForCausalLM(config).eval()
    short, long = "It is light.", "It is rather heavy for its size."
    alone = mean_states(model, CharacterTokenizer(), [short], "probe")
    batched = mean_states(model, CharacterTokenizer(), [short, long], "probe")
    assert alone.shape == (1, 3, 16) and batched.shape == (2, 3, 16)  # the embeddings and two layers
    torch.testing.assert_close(batched[0], alone[0], atol=1e-5, rtol=1e-5)
    assert not torch.allclose(batched[0], batched[1])


def test_the_base_models_middle_layer_reads_the_held_out_moderate_weight_as_ceramic():
    """The README's claim: the states carry what the agent's notes miss ("Its weight is moderate."
    read as `light` or `a little bit heavy` by the agent), learnt from the surface forms alone."""
    from pipeline.agent.backends.hf_model import load_base

    model, tokenizer = load_base()
    # index 12: the output of layer 12 (the last index is the final norm of the last layer kept)
    model.model.layers = model.model.layers[:13]
    weights = probed_sentences()["It weighs"]
    train = training_items(weights, SurfaceForms.load())
    held_out = held_out_items(weights, Paraphrases.load(TABLES[0]))
    states = mean_states(model, tokenizer, [item.text for item in [*train, *held_out]], "probe")
    probe = fit_probe(states[: len(train), 12], [item.label for item in train])
    read = dict(zip([item.text for item in held_out], probe.predict(states[len(train) :, 12]), strict=True))
    assert read["Its weight is moderate."] == "ceramic"
    assert sum(read[item.text] == item.label for item in held_out) >= 5  # of the 7 weight sentences


def test_a_layer_the_model_does_not_have_is_refused_by_name(capsys):
    from benchmarks.reading_probe import main

    with pytest.raises(SystemExit):
        main(["--layers", "12", "31"])
    assert "--layers [31]: the model's states are layers 0 (embeddings) to 30" in capsys.readouterr().err
