"""Typed parameters: every key is known, typed and in range, and every command checks them first."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from pipeline.cli import build_parser, main
from pipeline.params import Params, ParamsError, load_params, params_from_mapping
from pipeline.types import SoundMode, WeightMode

REPO_PARAMS = Path(__file__).resolve().parent.parent / "params.yaml"

# one invocation per command, with its required arguments (none of them needs to exist: the
# parameters are checked before any work)
COMMANDS = {
    "source": [],
    "prepare": [],
    "augment": [],
    "train": [],
    "test-sound": [],
    "calibrate": [],
    "predict": ["clip.wav"],
    "world": ["demo", "--seed", "1"],
    "browse": ["a.mcap", "--save", "a.rrd"],
    "show": ["a.mcap"],
    "index": ["episodes"],
    "episode": ["--agent", "bayes", "--sound-mode", "distinct", "--seed", "1"],
    "generate": ["--agent", "bayes", "--sound-mode", "distinct"],
    "evaluate": [],
    "export": ["episodes", "--out", "exported"],
    "demonstrations": [],
    "finetune": ["dataset"],
}


def document() -> dict:
    return yaml.safe_load(REPO_PARAMS.read_text())


def write(tmp_path: Path, doc: dict) -> Path:
    path = tmp_path / "params.yaml"
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    return path


def test_the_repository_parameters_load_as_typed_values() -> None:
    params = load_params(REPO_PARAMS)
    assert isinstance(params, Params)
    assert isinstance(params.protocols.extended.weight_mode, WeightMode)
    assert all(isinstance(mode, SoundMode) for mode in params.generate.sound_modes)
    assert params.train.channels == tuple(document()["train"]["channels"])


def test_every_command_is_covered() -> None:
    sub = next(a for a in build_parser()._actions if a.dest == "command")
    assert set(sub.choices) == set(COMMANDS)


@pytest.mark.parametrize("command", sorted(COMMANDS))
def test_a_typo_in_params_fails_every_command_naming_the_key(
    command: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    doc = document()
    doc["protocols"]["extended"]["max_roundz"] = doc["protocols"]["extended"].pop("max_rounds")
    path = write(tmp_path, doc)
    assert main(["--params", str(path), command, *COMMANDS[command]]) == 2
    error = capsys.readouterr().err
    assert "protocols.extended.max_roundz is not a parameter" in error and str(path) in error


@pytest.mark.parametrize(
    ("section", "key", "value", "expected"),
    [
        ("world", "timestep", 0, "world.timestep must be in (0, 0.01]"),
        ("seed", None, -1, "seed must be at least 0"),
        ("protocols", "extended", {"max_tokens": "many"}, "protocols.extended.max_tokens must be an integer"),
        (
            "protocols",
            "extended",
            {"weight_mode": "grams"},
            "protocols.extended.weight_mode must be one of adjective, numeric",
        ),
        (
            "protocols",
            "paper",
            {"sound_words": "mine"},
            "protocols.paper.sound_words must be one of official, table1",
        ),
        ("generate", "executor", "slurm", "generate.executor must be one of local, ray"),
        ("generate", "episodes", 10**12, "generate.episodes must be at most 100000 per setting and run"),
        ("generate", "workers", 1000, "generate.workers must be at most 64 with the local executor"),
        ("finetune", "demo_episodes", 10**12, "finetune.demo_episodes must be at most 100000 per cell"),
        ("split", "test_fraction", 0.9, "split.test_fraction plus val_fraction must leave clips"),
        ("split", "test", "random", "split.test must be one of release, seeded"),
        ("audio", "test_source", None, "p.yaml: audio.test_source must name the folder of the test clips"),
        ("augment", "noise", {"p": 0.5, "snr_db": [40, 10]}, "augment.noise.snr_db must be [low, high]"),
        ("train", "channels", [16, "wide"], "train.channels[1] must be an integer"),
        ("agent", "grammar", "yes", "agent.grammar must be true or false"),
        ("agent", "bayes", {"slip_rate": 1.5}, "agent.bayes.slip_rate must be a probability in [0, 1]"),
        ("finetune", "demo_slip_rate", -0.1, "finetune.demo_slip_rate must be a probability in [0, 1]"),
        ("finetune", "demo_crowded_share", 2, "finetune.demo_crowded_share must be a probability in [0, 1]"),
        ("finetune", "precision", "float16", "finetune.precision must be one of bfloat16, float32"),
        ("finetune", "reading_drills", -1, "finetune.reading_drills must be at least 0"),
        ("finetune", "embedding_noise", -1, "finetune.embedding_noise must be at least 0.0"),
        ("audio", "fetch", {"base_url": "ftp://example.org"}, "audio.fetch.base_url must be an http://"),
        ("audio", "fetch", {"retries": -1}, "audio.fetch.retries must be at least 0"),
        ("audio", "fetch", {"cache": 3}, "audio.fetch.cache must be a path"),
    ],
)
def test_bad_values_name_the_field(section: str, key: str | None, value: object, expected: str) -> None:
    doc = document()
    if key is None:
        doc[section] = value
    else:
        doc[section][key] = value
    with pytest.raises(ParamsError, match=expected.replace("(", r"\(").replace("[", r"\[")):
        params_from_mapping(doc, source="p.yaml")


def test_ray_actors_are_not_bounded_by_the_local_worker_limit() -> None:
    doc = document()
    doc["generate"] |= {"executor": "ray", "workers": 1000}  # capped at the cluster's CPUs instead
    assert params_from_mapping(doc).generate.workers == 1000


def test_the_seeded_split_needs_no_test_source() -> None:
    doc = document()
    doc["audio"]["test_source"], doc["split"]["test"] = None, "seeded"
    params = params_from_mapping(doc)
    assert params.audio.test_source is None and params.split.test == "seeded"
    assert load_params(REPO_PARAMS).split.test == "release"  # the release's split is the default


def test_an_unknown_nested_key_names_its_path() -> None:
    doc = document()
    doc["agent"]["openai"]["api_kee"] = "x"
    with pytest.raises(ParamsError, match=r"agent\.openai\.api_kee is not a parameter; agent\.openai takes"):
        params_from_mapping(doc)


def test_a_missing_required_key_is_named() -> None:
    doc = document()
    del doc["audio"]["source"]
    with pytest.raises(ParamsError, match=r"audio\.source is missing"):
        params_from_mapping(doc)


def test_yaml_syntax_errors_name_file_and_line(tmp_path: Path) -> None:
    path = tmp_path / "params.yaml"
    path.write_text("seed: 1\naudio:\n  source: [unclosed\n")
    with pytest.raises(ParamsError, match=r"params\.yaml: not valid YAML at line \d+"):
        load_params(path)


def test_a_missing_parameter_file_is_named(tmp_path: Path) -> None:
    with pytest.raises(ParamsError, match=r"nothing\.yaml not found"):
        load_params(tmp_path / "nothing.yaml")


def test_cli_options_are_checked_before_work(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit):
        main(
            [
                "--params",
                str(REPO_PARAMS),
                "episode",
                "--agent",
                "bayes",
                "--sound-mode",
                "distinct",
                "--seed",
                "-1",
            ]
        )
    assert "--seed: must not be negative" in capsys.readouterr().err
