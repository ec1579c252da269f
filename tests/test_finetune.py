"""The `finetune` stage on a handful of real episodes: the loss falls, the saved agent reloads and
answers an executable command in a scene it never saw; the `finetuned` / `hf:<dir>` specs, which load
nothing but agent folders."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from test_export import pipeline_root, recorded  # noqa: F401  (fixtures: real recorded episodes)

from finetune.train import run_finetune
from pipeline.agent.agent_folder import AGENT_MANIFEST, NotAnAgentFolder, Serving, serving
from pipeline.agent.spec import build_agent, parse_agent_spec
from pipeline.agent.transcript import Transcript
from pipeline.cli import main
from pipeline.digests import file_sha256
from pipeline.params import AgentParams, FinetuneParams, HFParams, ProtocolsParams
from pipeline.paths import PERCEPTION_CALIBRATION
from pipeline.protocols import protocol_rules
from pipeline.types import Protocol

PAPER = protocol_rules(Protocol.PAPER, ProtocolsParams())

# a few steps on a handful of conversations: enough to learn the commands, small enough for 2 cores
TINY_FIELDS = {
    "epochs": 4,
    "batch_size": 2,
    "learning_rate": 0.01,
    "warmup_steps": 1,
    "lora_rank": 8,
    "lora_layers": 6,
    "threads": 2,
}
TINY = FinetuneParams(**TINY_FIELDS)
SECOND_RUN = (  # the fine-tune in a process of its own, whose string hashing differs from this one's
    "import json, sys; from pathlib import Path; from finetune.train import run_finetune;"
    " from pipeline.params import FinetuneParams; dataset, out = map(Path, sys.argv[1:3]);"
    " run_finetune(dataset, out / 'agent', out / 'finetune.json', out / 'plots',"
    " FinetuneParams(**json.loads(sys.argv[3])), seed=7)"
)
UNSEEN = ("blue block on the left", "blue block on the right", "green block")  # not a trained scene


@pytest.fixture(scope="module")
def trained(recorded: Path, tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict]:  # noqa: F811
    """An agent fine-tuned on the recorded episodes (six seeds, both sound modes)."""
    folder = tmp_path_factory.mktemp("finetune")
    dataset = folder / "dataset"
    assert main(["export", str(recorded), "--out", str(dataset), "--val-fraction", "0"]) == 0
    result = run_finetune(dataset, folder / "agent", folder / "finetune.json", folder / "plots", TINY, seed=7)
    return folder, result.metrics | {"curve": result.curve}


def test_the_loss_falls_and_everything_is_written(trained: tuple[Path, dict]) -> None:
    folder, metrics = trained
    losses = [row["train_loss"] for row in metrics["curve"]]
    assert len(losses) == 24 and losses[-1] < losses[0]
    assert metrics["train_episodes"] == 12 and metrics["train_tokens"] > 0
    manifest = json.loads((folder / "agent" / AGENT_MANIFEST).read_text())
    dataset = json.loads((folder / "dataset" / "dataset.json").read_text())
    assert manifest["dataset"]["sha256"] == dataset["sha256"]
    assert len(manifest["base_model"]["sha256"]) == 64 and manifest["training"]["seed"] == 7
    trained_on = manifest["trained_on"]
    assert trained_on["episodes"] == 12 == sum(trained_on["sound_modes"].values())
    assert sum(trained_on["protocols"].values()) == 12 == sum(trained_on["objects"].values())
    rejected = sum(split["rejected_turns"] for split in dataset["splits"].values())
    assert trained_on["rejected_lines"] == rejected
    assert serving(manifest) == Serving("chat", dataset["prompt"]["name"], dataset["prompt"]["sha256"])
    adapter = json.loads((folder / "agent" / "adapter_config.json").read_text())
    assert adapter["target_modules"] == sorted(adapter["target_modules"])  # not a set's hash order
    written = json.loads((folder / "finetune.json").read_text())
    assert written["steps"] == 24 and not any("seconds" in key or "per_s" in key for key in written)
    assert written["surface_forms"] is None and trained_on["reworded_episodes"] == 0  # exported as recorded
    assert (folder / "plots" / "finetune_loss.png").stat().st_size > 0
    assert (folder / "plots" / "finetune_loss.csv").read_text().startswith("step,epoch,train_loss")


def test_the_saved_agent_reloads_and_answers_an_executable_command_for_an_unseen_scene(
    trained: tuple[Path, dict],
) -> None:
    """Both runtimes reload the agent and answer the same executable command in a scene it never
    saw. Every demonstration opens on the first object of its scene (bayes breaks ties in scene
    order), which a few steps on twelve conversations already teach; success rates at full size are
    in benchmarks/finetune.py."""
    folder, _ = trained
    transcript = Transcript(instruction="pick up the glass block", names=UNSEEN)
    transcript.add(0, "human", PAPER.chat.scene_text("pick up the glass block", UNSEEN), 0.0)
    answers = {}
    for runtime in ("llama_cpp", "transformers"):
        params = AgentParams(cache_dir=folder / f"cache-{runtime}", hf=HFParams(runtime=runtime))
        agent = build_agent(
            parse_agent_spec(f"hf:{folder / 'agent'}"),
            PAPER.agent_setup(params, folder / PERCEPTION_CALIBRATION),
        )
        assert agent.template.name == "finetuned"  # the template it was trained with, not agent.prompt
        answers[runtime] = agent.next(transcript)
        resolution = PAPER.chat.commands(seed=0).resolve(answers[runtime], UNSEEN, invalid_so_far=0)
        assert not resolution.invalid and resolution.command.object_name in UNSEEN, answers
    assert answers["llama_cpp"] == answers["transformers"]  # the merged GGUF is the same model


def test_the_gguf_holds_the_merged_weights_in_llama_cpp_layout(trained: tuple[Path, dict]) -> None:
    import gguf
    from peft import PeftModel

    from pipeline.agent.agent_folder import AGENT_GGUF
    from pipeline.agent.backends.gguf import default_model_path
    from pipeline.agent.backends.gguf_llama import permute_for_gguf
    from pipeline.agent.backends.hf_model import load_base

    folder, _ = trained
    base = {t.name: t for t in gguf.GGUFReader(str(default_model_path())).tensors}
    merged = {t.name: t for t in gguf.GGUFReader(str(folder / "agent" / AGENT_GGUF)).tensors}
    assert merged.keys() == base.keys()
    untouched = "blk.0.attn_q.weight"  # below the adapted layers: copied byte for byte, still quantised
    assert merged[untouched].tensor_type == base[untouched].tensor_type
    assert bytes(merged[untouched].data) == bytes(base[untouched].data)
    model, _ = load_base()
    reference = PeftModel.from_pretrained(model, str(folder / "agent")).merge_and_unload().state_dict()
    last = model.config.num_hidden_layers - 1
    heads = model.config.num_key_value_heads
    expected = permute_for_gguf(reference[f"model.layers.{last}.self_attn.k_proj.weight"].numpy(), heads)
    written = merged[f"blk.{last}.attn_k.weight"]
    assert written.tensor_type == gguf.GGMLQuantizationType.F32
    assert abs(written.data.reshape(expected.shape) - expected).max() < 1e-6


def test_a_second_run_on_the_same_machine_writes_the_same_agent_byte_for_byte(
    trained: tuple[Path, dict],
) -> None:
    """Adapter, merged GGUF and manifest are the same bytes when the fine-tune runs again, in another
    process, with the same data, parameters and seed."""
    folder, _ = trained
    again = folder / "again"
    hashing = {**os.environ, "PYTHONHASHSEED": "1"}  # sets of strings iterate in another order
    rerun = subprocess.run(
        [sys.executable, "-c", SECOND_RUN, str(folder / "dataset"), str(again), json.dumps(TINY_FIELDS)],
        env=hashing,
        capture_output=True,
        text=True,
        check=False,
    )
    assert rerun.returncode == 0, rerun.stderr
    first, second = (
        sorted(p.relative_to(root) for p in root.rglob("*") if p.is_file())
        for root in (folder / "agent", again / "agent")
    )
    assert first == second and any(p.name.endswith(".safetensors") for p in first)
    differing = [
        str(path)
        for path in first
        if file_sha256(folder / "agent" / path) != file_sha256(again / "agent" / path)
    ]
    assert not differing, f"not byte-identical across two runs: {differing}"


def test_specs() -> None:
    assert parse_agent_spec("finetuned").kind == "finetuned"
    assert parse_agent_spec("hf:models/other").argument == "models/other"
    for bad in ("hf", "finetuned:x", "finetuned+grammar"):
        with pytest.raises(ValueError, match="agent"):
            parse_agent_spec(bad)
    with pytest.raises(FileNotFoundError, match="matcha finetune"):
        params = AgentParams(hf=HFParams(model_dir=Path("no/such/agent")))
        build_agent(parse_agent_spec("finetuned"), PAPER.agent_setup(params, Path()))


@pytest.mark.parametrize("runtime", ["llama_cpp", "transformers"])
def test_hf_refuses_a_model_folder_that_finetune_did_not_write(tmp_path: Path, runtime: str) -> None:
    from transformers import LlamaConfig

    folder = tmp_path / "downloaded-model"  # a transformers model folder, without agent.json
    LlamaConfig(
        hidden_size=16, intermediate_size=32, num_hidden_layers=1, num_attention_heads=2
    ).save_pretrained(folder)
    params = AgentParams(cache=False, hf=HFParams(runtime=runtime))  # type: ignore[arg-type]
    with pytest.raises(
        NotAnAgentFolder, match=f"{folder} is not a fine-tuned agent folder: it has no agent.json"
    ):
        build_agent(parse_agent_spec(f"hf:{folder}"), PAPER.agent_setup(params, Path()))


class Foreign:
    """A Python object that only an unsafe (not weights-only) load would rebuild."""


def test_hf_refuses_a_pickled_adapter_without_advising_an_unsafe_load(tmp_path: Path) -> None:
    import torch
    from peft import LoraConfig

    from pipeline.agent.backends.gguf import default_model_path

    folder = tmp_path / "agent"  # an agent folder for the installed base whose adapter is a pickle
    LoraConfig(r=2, target_modules=["q_proj"]).save_pretrained(folder)
    torch.save({"thing": Foreign()}, folder / "adapter_model.bin")
    base = default_model_path()
    manifest = {"base_model": {"file": base.name, "sha256": file_sha256(base)}}
    (folder / AGENT_MANIFEST).write_text(json.dumps(manifest), encoding="utf-8")
    params = AgentParams(cache=False, hf=HFParams(runtime="transformers"))
    with pytest.raises(ValueError) as caught:  # was torch's advice to pass weights_only=False
        build_agent(parse_agent_spec(f"hf:{folder}"), PAPER.agent_setup(params, Path()))
    message = str(caught.value)
    assert message.startswith(f"{folder / 'adapter_model.bin'}: a pickled adapter is not loaded")
    assert "never unpickled" in message and "weights_only" not in message


def test_bfloat16_products_give_the_float32_loss_to_within_a_percent() -> None:
    """`finetune.precision: bfloat16` changes the arithmetic (autocast), not what is optimised."""
    import torch

    from finetune.data import Example
    from finetune.train import assistant_loss, collate, with_adapter
    from pipeline.agent.backends.hf_model import load_base
    from pipeline.params import FinetuneParams

    base, tokenizer = load_base()
    model = with_adapter(base, FinetuneParams(lora_rank=4))
    ids = tokenizer("Human: pick up the glass block.\nAI: robot.weigh(blue block)\n")["input_ids"]
    batch = collate([Example(ids, ids)], pad_id=0)
    with torch.no_grad():
        exact, _, count = assistant_loss(model, batch, "float32")
        fast, _, _ = assistant_loss(model, batch, "bfloat16")
    assert int(count) == len(ids) - 1
    assert float(fast) != float(exact) and abs(float(fast) - float(exact)) < 0.01 * float(exact)


def test_embedding_noise_is_bounded_drawn_while_training_only_and_removed_after_training() -> None:
    """`finetune.embedding_noise` (NEFTune): uniform noise within alpha/sqrt(L·d) on the input
    embeddings while the model trains, none in evaluation, and no hook left once training ends."""
    import math

    import torch
    from transformers import LlamaConfig, LlamaForCausalLM

    from finetune.data import Example
    from finetune.train import noisy_embeddings, train_adapter, with_adapter

    config = LlamaConfig(
        vocab_size=32, hidden_size=16, intermediate_size=32, num_hidden_layers=2,
        num_attention_heads=2, num_key_value_heads=2,
    )  # fmt: skip
    torch.manual_seed(0)
    model = with_adapter(LlamaForCausalLM(config), FinetuneParams(lora_rank=2, lora_layers=1))
    embed = model.get_base_model().model.embed_tokens
    ids = torch.arange(10).unsqueeze(0)
    with torch.no_grad():
        clean = embed(ids)
        model.train()
        with noisy_embeddings(model, 0.0):
            assert torch.equal(embed(ids), clean)
        with noisy_embeddings(model, 5.0):
            shift = (embed(ids) - clean).abs()
            assert 0 < float(shift.max()) <= 5.0 / math.sqrt(10 * 16)
            model.eval()
            assert torch.equal(embed(ids), clean)
        model.train()
        with pytest.raises(RuntimeError, match="interrupted"), noisy_embeddings(model, 5.0):
            raise RuntimeError("interrupted")
        assert not embed._forward_hooks and torch.equal(embed(ids), clean)
    example = Example(list(range(10)), list(range(10)))
    train_adapter(model, [example], FinetuneParams(embedding_noise=5.0, warmup_steps=1), seed=0, pad_id=0)
    assert not embed._forward_hooks
