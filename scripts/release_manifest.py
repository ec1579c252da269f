"""Write the release manifest (pipeline/audio/release_clips.yaml) from local copies of the clips.

    python scripts/release_manifest.py <folder of the train clips> <folder of the test clips>

The folders are the ones `audio.source` and `audio.test_source` name in params.yaml (where the
clips come from and how they are checked: datasets/ycb_impact/README.md). Each copy is laid out as
`prepare` reads it (`<material>/Clip_N.wav`) and must be byte-identical to the release's clips at
COMMIT (`Sound/resources/<material>/train/Clip_N.wav`, `.../test/Clip_N.wav`).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import yaml

from pipeline.audio.release import RELEASE_MANIFEST
from pipeline.audio.sources import natural_key
from pipeline.digests import file_sha256

REPOSITORY = "xf-zhao/Matcha-agent"
COMMIT = "4b198ba531136ef0adeaca3c3ac94b2a732dafd1"
HEADER = f"""\
# The clips `matcha source` fetches when audio.source does not exist (datasets/ycb_impact/README.md):
# the clips of the Matcha authors' release, github.com/{REPOSITORY} at the commit below: clips are its
# train clips (audio.source), test_clips its test clips (audio.test_source, fetched when that folder
# does not exist). path: below the source folder, as `prepare` reads it; release: the path in the repository.
# Written by scripts/release_manifest.py from a byte-identical copy; sizes in bytes.
"""


def entries(folder: Path, release_folder: str) -> list[dict[str, object]]:
    """The manifest entries of the clips in `folder` (`<material>/<file>`), kept in the release at
    `Sound/resources/<material>/<release_folder>/<file>`."""
    files = sorted(folder.glob("*/*.wav"), key=lambda p: natural_key(p.relative_to(folder).as_posix()))
    return [
        {
            "path": f"{path.parent.name}/{path.name}",
            "release": f"Sound/resources/{path.parent.name}/{release_folder}/{path.name}",
            "size": path.stat().st_size,
            "sha256": file_sha256(path),
        }
        for path in files
    ]


def manifest_text(train: Path, test: Path) -> str:
    """The manifest of the train clips in `train` and the test clips in `test`, as written to the
    repository."""
    document = {
        "repository": REPOSITORY,
        "commit": COMMIT,
        "clips": entries(train, "train"),
        "test_clips": entries(test, "test"),
    }
    return HEADER + yaml.safe_dump(document, sort_keys=False, default_flow_style=None, width=1000)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("train", type=Path, help="local copy of the train clips, <material>/Clip_N.wav")
    parser.add_argument("test", type=Path, help="local copy of the test clips, <material>/Clip_N.wav")
    parser.add_argument("--out", type=Path, default=RELEASE_MANIFEST, help=f"default: {RELEASE_MANIFEST}")
    args = parser.parse_args()
    args.out.write_text(manifest_text(args.train, args.test), encoding="utf-8")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
