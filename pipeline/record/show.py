"""`matcha show`: an episode file's metadata, scene, transcript and outcome in the terminal.

Every recorded text goes through `_shown` before it reaches Rich: its control characters are
written as escapes (`pipeline.printable`: an ANSI or OSC sequence from an LLM is shown, not obeyed),
and it becomes a Rich `Text`, which Rich prints as it is: brackets (the scene list
`[orange block, …]`) are not console markup and `:thumbs_up:` is not an emoji code.
"""

from __future__ import annotations

from pathlib import Path

from rich.console import Console
from rich.panel import Panel
from rich.table import Table
from rich.text import Text

from pipeline.printable import printable
from pipeline.record import topics as t
from pipeline.record.metadata import json_field
from pipeline.record.reader import EpisodeRecord, read_episode


def _shown(text: str, style: str = "") -> Text:
    """Recorded text as Rich prints it literally: control characters visible, no markup, no emoji."""
    return Text(printable(text), style=style)


SPEAKER_STYLES = {
    "human": "bold cyan",
    "ai": "bold green",
    "feedback": "yellow",
    "system": "red",
    "explanation": "magenta",
}


def _key_values(title: str, record: dict[str, str]) -> Table:
    table = Table(title=title, show_header=False, title_justify="left")
    table.add_column("key", style="bold")
    table.add_column("value", overflow="fold")
    for key in sorted(record):
        table.add_row(_shown(key), _shown(record[key]))
    return table


def _scene_table(record: EpisodeRecord) -> Table:
    scene = record.metadata.get(t.META_SCENE, {})
    truth = record.metadata.get(t.META_GROUND_TRUTH, {})
    table = Table(
        title=_shown(f"scene: {scene.get('instruction', '?')} (target: {scene.get('target', '?')})"),
        title_justify="left",
    )
    for column in ("id", "name", "colour", "shape", "position", "material", "mass (g)"):
        table.add_column(column)
    for obj in json_field(scene, "objects", []):
        hidden = json_field(truth, obj["object_id"], {})
        position = ", ".join(f"{v:.3f}" for v in obj["position"])
        mass = f"{1000 * hidden['mass_kg']:.0f}" if "mass_kg" in hidden else "?"
        texts = (
            obj["object_id"],
            obj["name"],
            obj["colour"],
            obj["shape"],
            position,
            hidden.get("material", "?"),
        )
        table.add_row(*map(_shown, texts), mass)
    return table


def _transcript(record: EpisodeRecord) -> Table:
    table = Table(title="transcript", title_justify="left")
    table.add_column("t (s)", justify="right")
    table.add_column("round", justify="right")
    table.add_column("speaker")
    table.add_column("text", overflow="fold")
    for turn in record.turns:
        speaker = _shown(turn.speaker, SPEAKER_STYLES.get(turn.speaker, ""))
        table.add_row(f"{turn.sim_time:.2f}", str(turn.round), speaker, _shown(turn.text))
    return table


def _knocks_table(record: EpisodeRecord) -> Table:
    """Which recording each knock played: the file below its source folder, its sha256, the crop."""
    knocks = [
        (sim_ns, knock, knock.path or "(synthesised thud)") for sim_ns, knock in record.knock_recordings
    ]
    table = Table(title="knocks: the recordings played", title_justify="left")
    table.add_column("t (s)", justify="right")
    table.add_column("object", overflow="fold")
    table.add_column("source", overflow="fold")
    # the file is what a reader looks for: never cut or folded
    table.add_column("file", no_wrap=True, min_width=max(len(_shown(file)) for _, _, file in knocks))
    table.add_column("sha256", overflow="fold")
    table.add_column("crop start (s)", justify="right")
    table.add_column("gain", justify="right")
    for sim_ns, knock, file in knocks:
        texts = (knock.object_id, knock.source, file, knock.sha256)
        numbers = (f"{knock.crop_start_s:.4f}", f"{knock.gain:.2f}")
        table.add_row(f"{sim_ns / 1e9:.2f}", *map(_shown, texts), *numbers)
    return table


def _outcome_panel(record: EpisodeRecord) -> Panel:
    outcome = record.outcome
    if outcome is None:
        body = "[red]no outcome record: the file was cut short (writer killed or crashed)[/]"
        return Panel(body, title="outcome: INCOMPLETE", border_style="red")
    colour = "green" if outcome.success else "red"
    state = ("SUCCESS" if outcome.success else "FAILURE") + ("" if outcome.complete else ", INCOMPLETE")
    recorded = record.metadata[t.META_OUTCOME]  # every field as written, the LLM totals included
    lines = [
        Text.assemble(_shown(key, "bold"), ": ", _shown(value)) for key, value in sorted(recorded.items())
    ]
    return Panel(Text("\n").join(lines), title=f"outcome: {state}", border_style=colour)


def show_episode(path: Path, console: Console | None = None) -> EpisodeRecord:
    """Print one episode; returns what was read."""
    console = console or Console()
    record = read_episode(path)
    console.rule(_shown(str(path), "bold"))
    if record.truncated:
        console.print("[red]this file is truncated: showing everything up to the cut[/]")
    console.print(_key_values("episode", record.metadata.get(t.META_EPISODE, {})))
    console.print(_scene_table(record))
    console.print(_transcript(record))
    if record.knock_recordings:
        console.print(_knocks_table(record))
    calls = record.llm_calls
    if calls:
        tokens = sum(call.get("prompt_tokens") or 0 for call in calls)
        completion = sum(call.get("completion_tokens") or 0 for call in calls)
        latency = sum(call.get("latency_s") or 0.0 for call in calls)
        console.print(
            f"LLM: {len(calls)} calls, {tokens} prompt + {completion} completion tokens,"
            f" {latency:.2f} s latency"
        )
    console.print(_outcome_panel(record))
    counts = ", ".join(f"{topic} {count}" for topic, count in sorted(record.message_counts.items()))
    console.print(_shown(f"messages: {counts}", "dim"))
    console.print(_shown(f"attachments: {', '.join(sorted(record.attachments)) or 'none'}", "dim"))
    return record
