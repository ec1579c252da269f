"""What a model's hidden states already tell of wording it never saw: a linear probe per layer.

    python -m benchmarks.reading_probe                           # the base model, both held-out tables
    python -m benchmarks.reading_probe --agent models/agent      # the fine-tuned agent's states
    python -m benchmarks.reading_probe --table my_table.tsv --layers 12 21

For every sound, touch and weight sentence of the extended protocol whose gist is a Table 1 word
(`pipeline.agent.planners.gist`), the mean hidden state of each decoder layer is read for every
surface form the export re-words it to (`pipeline/export/surface_forms.yaml`) and for the sentence
itself; per kind of sentence and per layer, a multinomial logistic regression learns from them the
materials the sentence names, and reads each table's paraphrase of the same sentences. The forms
never come near a table's sentences (`tests/test_export_wording.py`), so a paraphrase the probe
reads right is one whose meaning the states carry, apart from its words: where the probe reads a
table and the agent's notes do not (`python -m eval.reading`), the fine-tune has not learnt to use
what the model knows. Nothing is written.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch
from tqdm import tqdm

from pipeline.agent.planners.gist import evidence_gist, gist_materials
from pipeline.export.wording import SurfaceForms
from pipeline.perception.vocabulary import DESCRIPTIONS
from pipeline.protocols.extended import extended_sentences
from pipeline.protocols.paraphrased import PARAPHRASES, Paraphrases

REPO_ROOT = Path(__file__).resolve().parent.parent
TABLES = (PARAPHRASES, REPO_ROOT / "benchmarks" / "data" / "paraphrases_b.tsv")
KINDS = ("It sounds", "It feels", "It weighs")  # a sentence's kind: how it starts
BATCH = 64


def materials_named(sentence: str) -> str:
    """The materials whose Table 1 words hold the gist of `sentence`, in Table 1's order, joined ("" for
    none)."""
    named = gist_materials(evidence_gist(sentence))
    return "+".join(material for material in DESCRIPTIONS if material in named)


@dataclass(frozen=True)
class Item:
    """A sentence to probe and the materials its canonical sentence names (the label)."""

    text: str
    label: str


def probed_sentences() -> dict[str, list[str]]:
    """Kind → the canonical sentences of that kind whose gist names materials."""
    kinds: dict[str, list[str]] = {kind: [] for kind in KINDS}
    for sentence in extended_sentences():
        kind = next((kind for kind in KINDS if sentence.startswith(f"{kind} ")), None)
        if kind and materials_named(sentence):
            kinds[kind].append(sentence)
    return kinds


def training_items(sentences: Sequence[str], forms: SurfaceForms) -> list[Item]:
    """Every surface form of each sentence, and the sentence, labelled by what it names."""
    return [Item(text, materials_named(s)) for s in sentences for text in (s, *forms.forms(s))]


def held_out_items(sentences: Sequence[str], table: Paraphrases) -> list[Item]:
    """The table's paraphrase of each sentence, labelled by what the sentence names."""
    return [Item(table.paraphrase(s), materials_named(s)) for s in sentences]


def mean_states(model: Any, tokenizer: Any, texts: Sequence[str], label: str) -> torch.Tensor:
    """(texts, layers + 1, width): each text's hidden states averaged over its tokens, per layer
    (the embeddings first, the last layer's after the model's final norm, as transformers gives them)."""
    tokenizer.padding_side = "right"
    batches = []
    with torch.no_grad():
        for start in tqdm(range(0, len(texts), BATCH), desc=label, unit="batch", leave=False):
            encoded = tokenizer(list(texts[start : start + BATCH]), return_tensors="pt", padding=True)
            states = model(**encoded, output_hidden_states=True).hidden_states
            mask = encoded["attention_mask"].unsqueeze(-1).float()
            batches.append(torch.stack([(s * mask).sum(1) / mask.sum(1) for s in states], dim=1))
    return torch.cat(batches)


@dataclass(frozen=True)
class Probe:
    """A multinomial logistic regression over standardised features."""

    classes: tuple[str, ...]
    mean: torch.Tensor
    scale: torch.Tensor
    weights: torch.Tensor
    bias: torch.Tensor

    def predict(self, features: torch.Tensor) -> list[str]:
        """The class each row of `features` is read as."""
        logits = ((features - self.mean) / self.scale) @ self.weights + self.bias
        return [self.classes[i] for i in logits.argmax(1).tolist()]


def fit_probe(features: torch.Tensor, labels: Sequence[str], l2: float = 1e-3) -> Probe:
    """The probe of `labels` from `features` (L2 penalty `l2`), fitted by L-BFGS."""
    classes = tuple(sorted(set(labels)))
    target = torch.tensor([classes.index(label) for label in labels])
    mean, scale = features.mean(0), features.std(0) + 1e-6
    inputs = (features - mean) / scale
    weights = torch.zeros(inputs.shape[1], len(classes), requires_grad=True)
    bias = torch.zeros(len(classes), requires_grad=True)
    optimiser = torch.optim.LBFGS([weights, bias], max_iter=500, line_search_fn="strong_wolfe")

    def loss() -> torch.Tensor:
        optimiser.zero_grad()
        value = torch.nn.functional.cross_entropy(inputs @ weights + bias, target)
        value = value + l2 * weights.square().sum()
        value.backward()
        return value

    optimiser.step(loss)
    return Probe(classes, mean, scale, weights.detach(), bias.detach())


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "--agent", type=Path, help="an agent folder of `matcha finetune` (default: the base model)"
    )
    parser.add_argument("--table", type=Path, nargs="+", default=list(TABLES), help="held-out tables")
    parser.add_argument("--layers", type=int, nargs="*", help="layers to print (default: every third)")
    args = parser.parse_args(argv)
    if args.agent:
        from pipeline.agent.backends.hf_model import load_agent_model

        model, tokenizer, _ = load_agent_model(args.agent)
    else:
        from pipeline.agent.backends.hf_model import load_base

        model, tokenizer = load_base()
    layer_count = model.config.num_hidden_layers
    outside = [layer for layer in args.layers or () if not 0 <= layer <= layer_count]
    if outside:
        parser.error(f"--layers {outside}: the model's states are layers 0 (embeddings) to {layer_count}")
    forms, tables = SurfaceForms.load(), [Paraphrases.load(path) for path in args.table]
    print(f"states of {args.agent or 'the base model'}; held out: {', '.join(map(str, args.table))}")
    for kind, sentences in probed_sentences().items():
        train = training_items(sentences, forms)
        tests = [held_out_items(sentences, table) for table in tables]
        train_states = mean_states(model, tokenizer, [i.text for i in train], kind)
        test_states = [mean_states(model, tokenizer, [i.text for i in t], kind) for t in tests]
        layers = args.layers or range(0, layer_count + 1, 3)
        print(f"{kind} ...: {len(sentences)} sentences, {len(train)} training forms")
        for layer in layers:
            probe = fit_probe(train_states[:, layer], [i.label for i in train])
            cells = []
            for items, states in zip(tests, test_states, strict=True):
                read = probe.predict(states[:, layer])
                wrong = [f"{i.text!r} as {r}" for i, r in zip(items, read, strict=True) if r != i.label]
                right = len(items) - len(wrong)
                cells.append(f"{right}/{len(items)}" + (f" ({'; '.join(wrong)})" if wrong else ""))
            print(f"  layer {layer:2d}: " + " | ".join(cells))


if __name__ == "__main__":
    main()
