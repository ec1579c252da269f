"""Subcommands of the world part: `matcha world demo`."""

from __future__ import annotations

import argparse
from pathlib import Path

DEMO_SKILLS = ("knock_on", "touch", "weigh", "pick_up")


def _perceivers(args: argparse.Namespace) -> dict[str, object] | None:
    """Perceivers for both sound modes, or None (with a note) when calibration or sound model is missing."""
    from pipeline.params import load_params, section
    from pipeline.perception.perceiver import Perceiver

    missing = [p for p in (args.calibration, args.sound_model) if not Path(p).is_file()]
    if missing:
        print(f"note: {', '.join(missing)} not found: showing readings only (run `dvc repro calibrate`)")
        return None
    weight_mode = section(load_params(args.params), "agent").get("weight_mode", "adjective")
    return {
        mode: Perceiver(
            Path(args.calibration), Path(args.sound_model), Path(args.dataset), mode, weight_mode, args.seed
        )
        for mode in ("distinct", "indistinct")
    }


def run_demo(args: argparse.Namespace) -> int:
    """Run every skill on every object of one scene; print readings and sentences, save frames as PNG."""
    from PIL import Image

    from pipeline.params import load_params, section
    from pipeline.world.world import World

    world = World(section(load_params(args.params), "world"), render=True)
    perceivers = _perceivers(args)
    scene = world.reset(args.seed)
    out = Path(args.out or f"plots/world_demo/seed{args.seed}")
    out.mkdir(parents=True, exist_ok=True)
    Image.fromarray(world.scene_frame.rgb).save(out / "scene.png")
    print(f'Human: "{scene.instruction}" in the scene contains [{", ".join(scene.names)}]')
    for obj in scene.objects:
        truth = obj.truth
        print(
            f"  {obj.name} ({obj.object_id}): {truth.material}, {truth.mass_kg * 1000:.1f} g, "
            f"{'soft' if truth.soft else 'hard'}{'  <- target' if obj.object_id == scene.target_id else ''}"
        )
    for skill in DEMO_SKILLS:
        for obj in scene.objects:
            result = world.execute(skill, obj.object_id)
            readings = ", ".join(f"{k}={v:.4g}" for k, v in result.readings.items())
            status = "ok" if result.motion_ok else f"FAILED: {result.failure}"
            print(
                f"> robot.{skill}({obj.name})  [{status}; "
                f"t={result.t_start:.2f}-{result.t_end:.2f} s] {readings}"
            )
            if perceivers is not None:
                for mode, perceiver in perceivers.items():
                    if mode == "indistinct" and skill != "knock_on":
                        continue
                    label = f"Feedback ({mode})" if skill == "knock_on" else "Feedback"
                    print(f"  {label}: {perceiver.describe(obj, result).text}")
            for frame in result.frames:
                Image.fromarray(frame.rgb).save(out / f"{skill}_{obj.object_id}.png")
    world.close()
    print(f"frames saved under {out}/")
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    """Add `world demo` to the `matcha` parser."""
    world = sub.add_parser("world", help="the MuJoCo world")
    world_sub = world.add_subparsers(dest="world_command", required=True, metavar="WORLD_COMMAND")
    demo = world_sub.add_parser("demo", help="run every skill on every object of one scene")
    demo.add_argument("--seed", type=int, required=True, help="scenario seed")
    demo.add_argument(
        "--out", default=None, help="folder for the PNG frames (default plots/world_demo/seed<N>)"
    )
    demo.add_argument("--calibration", default="models/perception.json", help="perception calibration")
    demo.add_argument("--sound-model", default="models/sound.pt", help="trained sound classifier")
    demo.add_argument("--dataset", default="datasets/ycb_impact", help="folder of clips.parquet and clips/")
    demo.set_defaults(handler=run_demo)
