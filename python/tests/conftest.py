"""What the tests share: the repository, the command line's binary, and
running it."""

import os
import pathlib
import subprocess

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]


def binary() -> pathlib.Path:
    """The command line built from this checkout (scripts/test sets
    HFSWEEP_BIN; else the release build under the cargo target directory)."""
    if "HFSWEEP_BIN" in os.environ:
        return pathlib.Path(os.environ["HFSWEEP_BIN"])
    target = pathlib.Path(os.environ.get("CARGO_TARGET_DIR", ROOT / "target"))
    return target / "release" / "hfsweep"


@pytest.fixture(scope="session")
def cli():
    """Runs `hfsweep ARGS…` from the repository's root; returns the result."""
    path = binary()
    if not path.exists():
        pytest.fail(f"{path}: no hfsweep binary; run `cargo build --release` or set HFSWEEP_BIN")

    def run(*args, check=True):
        done = subprocess.run(
            [str(path), *map(str, args)], cwd=ROOT, capture_output=True, text=True
        )
        if check and done.returncode != 0:
            raise AssertionError(f"hfsweep {' '.join(map(str, args))}: {done.stderr}")
        return done

    return run
