"""Benchmark of the whole pipeline: `dvc repro` stage times from a fresh copy, the no-change
`dvc repro`, episodes/s of `matcha generate` with 1 and 2 workers, and the success rates against
the paper. Prints its figures.

    python -m benchmarks.pipeline                      # defaults of params.yaml (long)
    python -m benchmarks.pipeline --episodes 10 --agents bayes sound_rule random gguf
    python -m benchmarks.pipeline --repo /path/to/a/repro/copy --skip-repro   # speed only
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from benchmarks.workspace import copy_repo, shared_sources, tool_environment

PLANNERS = ("bayes", "sound_rule", "random")


def timed(command: list[str], cwd: Path) -> float:
    """Run a command; its wall time in seconds (a failure stops the benchmark with its output)."""
    started = time.perf_counter()
    done = subprocess.run(command, cwd=cwd, env=tool_environment(), capture_output=True, text=True)
    elapsed = time.perf_counter() - started
    if done.returncode != 0:
        sys.exit(
            f"{' '.join(command)} failed ({done.returncode}):\n{done.stdout[-3000:]}\n{done.stderr[-3000:]}"
        )
    return elapsed


def stage_names(repo: Path) -> list[str]:
    """The pipeline's stages in DAG order (dvc's own listing follows dvc.yaml, which is in order)."""
    listed = subprocess.run(
        ["dvc", "stage", "list", "--name-only"],
        cwd=repo,
        env=tool_environment(),
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    return [line.strip() for line in listed.splitlines() if line.strip()]


def run_repro(repo: Path) -> None:
    total = 0.0
    print("== dvc repro, stage by stage, from a fresh copy")
    for stage in stage_names(repo):
        seconds = timed(["dvc", "repro", "--single-item", stage], repo)
        total += seconds
        print(f"  {stage:36s} {seconds:8.1f} s")
    print(f"  {'total':36s} {total:8.1f} s  ({total / 60:.1f} min; target <= 20 min on 2 cores)")
    seconds = timed(["dvc", "repro"], repo)
    print(f"== dvc repro with nothing changed: {seconds:.2f} s (target <= 10 s)")


def steady_rate(out: Path, workers: int) -> float:
    """Episodes/s once every worker is running: from the `workers`-th finished file to the last."""
    finished = sorted(p.stat().st_mtime for p in out.glob("*.mcap"))
    if len(finished) <= workers:
        return float("nan")
    return (len(finished) - workers) / (finished[-1] - finished[workers - 1])


def run_speed(repo: Path, agents: list[str], episodes: int) -> None:
    print(f"== matcha generate, {episodes} episodes, 1 vs 2 local workers")
    print("   wall: whole command incl. worker start-up; steady: after every worker's first episode")
    with tempfile.TemporaryDirectory(prefix="matcha-bench-") as scratch:
        for agent in agents:
            wall, steady = {}, {}
            for workers in (1, 2):
                out = Path(scratch) / f"{agent}-w{workers}"
                command = [
                    "matcha",
                    "generate",
                    "--agent",
                    agent,
                    "--sound-mode",
                    "distinct",
                    "--episodes",
                    str(episodes),
                    "--workers",
                    str(workers),
                    "--out",
                    str(out),
                ]
                seconds = timed(command, repo)
                wall[workers], steady[workers] = episodes / seconds, steady_rate(out, workers)
                print(
                    f"  {agent:14s} workers={workers}: {seconds:7.1f} s, wall {wall[workers]:.3f} episodes/s,"
                    f" steady {steady[workers]:.3f} episodes/s"
                )
            print(
                f"  {agent:14s} speed-up 2 vs 1 worker: wall {wall[2] / wall[1]:.2f}x,"
                f" steady {steady[2] / steady[1]:.2f}x (target >= 1.7x)"
            )


def report_results(repo: Path) -> None:
    path = repo / "metrics/episodes.json"
    if not path.is_file():
        return
    metrics = json.loads(path.read_text())
    paper = {
        "bayes": "text-davinci-003 90.57 / 56.67",
        "gguf": "text-ada-001 28.57 / 19.05",
        "gguf+grammar": "text-ada-001 28.57 / 19.05",
    }
    print("== success rate (distinct / indistinct) against the paper")
    runs = dict.fromkeys(name.rsplit("-", 1)[0] for name in metrics["settings"])  # <protocol>-<agent>
    for run in runs:
        cells = []
        for mode in ("distinct", "indistinct"):
            score = metrics["settings"].get(f"{run}-{mode}")
            rate = score and score["success_rate"]
            cells.append("—" if rate is None else f"{100 * rate:.2f}% (n={score['complete']})")
        agent = run.split("-", 1)[1]
        print(f"  {run:24s} {cells[0]:>18s} / {cells[1]:<18s} paper: {paper.get(agent, '—')}")
    theory = metrics["baselines"]["sound_only_theory"]
    if theory is not None:
        print(
            f"  sound-only theory {100 * theory:.2f}% at"
            f" p on the test clips = {100 * metrics['baselines']['sound_test_accuracy']:.2f}%"
            " (paper 89.18% at p = 93.33%)"
        )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repo", type=Path, help="use this repository copy instead of a fresh one")
    parser.add_argument("--skip-repro", action="store_true", help="only the worker speed figures")
    parser.add_argument("--episodes", type=int, help="override generate.episodes for the repro")
    parser.add_argument(
        "--agents", nargs="+", help="override generate.agents.paper and .extended for the repro"
    )
    parser.add_argument("--speed-episodes", type=int, default=50, help="episodes per speed run")
    parser.add_argument("--speed-agents", nargs="+", default=list(PLANNERS))
    parser.add_argument(
        "--workdir", type=Path, help="make the fresh copy here and keep it (default: a temp dir)"
    )
    args = parser.parse_args()
    os.environ.setdefault("MUJOCO_GL", "egl")  # as the Makefile does

    overrides: dict = {"audio": shared_sources()}
    agents = {"paper": args.agents, "extended": args.agents} if args.agents else None
    generate = {k: v for k, v in {"episodes": args.episodes, "agents": agents}.items() if v is not None}
    if generate:
        overrides["generate"] = generate
    with tempfile.TemporaryDirectory(prefix="matcha-bench-repo-") as scratch:
        repo = args.repo or copy_repo(args.workdir or Path(scratch), params=overrides)
        print(f"repository: {repo}  (overrides: {json.dumps(overrides)})")
        if not args.skip_repro:
            run_repro(repo)
        run_speed(repo, args.speed_agents, args.speed_episodes)
        report_results(repo)


if __name__ == "__main__":
    main()
