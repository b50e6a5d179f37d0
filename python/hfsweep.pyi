"""Dense sweeps of human-feedback actor-critic trials, as Arrow tables.

The same engine as the `hfsweep` command line: a sweep runs into a results
directory the command reads, and the command's directories open here.
"""

import os
import pathlib
from typing import Any, Callable, Literal, Optional, Sequence, Union

__version__: str

class InputError(ValueError):
    """Bad input, refused before any work, with the command line's message.

    `file`, `line` and `column` say where it stands and `group` and `key`
    what it names, where the message gives them (else None).
    """

    file: Optional[str]
    line: Optional[int]
    column: Optional[int]
    group: Optional[str]
    key: Optional[str]

class Table:
    """A table of results behind the Arrow PyCapsule interface: read it
    with `pyarrow.table(t)` (and `.to_pandas()`), `polars.DataFrame(t)`
    (`polars.from_arrow(t)` gives a Series of structs), or duckdb
    (`duckdb.sql("select * from t")`)."""

    @property
    def num_rows(self) -> int: ...
    @property
    def column_names(self) -> list[str]: ...
    def __len__(self) -> int: ...
    def __arrow_c_stream__(self, requested_schema: Optional[object] = None) -> object: ...
    def __arrow_c_schema__(self) -> object: ...
    def to_pandas(self) -> Any:
        """A pandas DataFrame (needs pyarrow)."""
    def to_polars(self) -> Any:
        """A polars DataFrame (needs polars)."""
    def _repr_html_(self) -> str:
        """HTML a notebook shows: the first and last ten rows of a long table."""

class Sweep:
    """A validated, expanded sweep: its groups, cells and trials."""

    def __init__(self, spec: dict[str, Any]) -> None:
        """A sweep from a dict of the sweep file's structure."""
    @staticmethod
    def from_file(path: Union[str, os.PathLike[str]]) -> Sweep: ...
    @staticmethod
    def from_toml(text: str, origin: str = "<string>") -> Sweep: ...
    def to_toml(self) -> str: ...
    @property
    def name(self) -> str: ...
    @property
    def seed(self) -> int: ...
    @property
    def steps(self) -> int: ...
    @property
    def trials(self) -> int: ...
    def plan(self, estimate: bool = False) -> dict[str, Any]:
        """Groups, cells, trials, steps, bins, the CPU backend's memory, and
        with `estimate=True` the seconds it takes here (`seconds`)."""

Keys = Union[str, Sequence[str], None]

class Results:
    """A results directory, read through its manifests."""

    @property
    def dir(self) -> pathlib.Path: ...
    @property
    def run(self) -> Optional[dict[str, Any]]:
        """What the run that returned this did (None for `hfsweep.open`):
        `backend`, `trials` written of its share (`total`), of them
        `resumed` (written before), `diverged`, `parts`, `seconds`,
        `interrupted`, and `grown_from`, the trials of the sweep the
        directory held where this run grew it (else None)."""
    def trials(self) -> Table: ...
    def curves(self) -> Table: ...
    def feedback(self) -> Table:
        """The feedback log's events, of the trials that recorded theirs."""
    def paths(self) -> Table:
        """The feedback log's paths: the arm and its target at every step."""
    def cells(self) -> Table: ...
    def summarize(
        self,
        by: Keys = None,
        *,
        bins: int = ...,
        importance: bool = False,
        tuning: bool = False,
        pbt: bool = False,
        compare: Keys = None,
        failures: str = "exclude",
        test: Literal["t", "rank"] = "t",
        fail_above: Optional[float] = None,
    ) -> Table: ...
    def compare(
        self,
        groups: Keys,
        *,
        failures: str = "exclude",
        test: Literal["t", "rank"] = "t",
        fail_above: Optional[float] = None,
    ) -> Table: ...
    def claims(
        self,
        by: Keys = None,
        *,
        failures: str = "exclude",
        test: Literal["t", "rank"] = "t",
        fail_above: Optional[float] = None,
    ) -> Table: ...
    def plot(
        self,
        out: Union[str, os.PathLike[str], None] = None,
        *,
        by: Optional[str] = None,
        x: Optional[str] = None,
        y: Optional[str] = None,
        bins: int = 8,
        compare: Union[bool, Keys] = None,
        pbt: bool = False,
        fail_above: Optional[float] = None,
    ) -> list[pathlib.Path]: ...
    def report(
        self,
        out: Union[str, os.PathLike[str], None] = None,
        *,
        claims_by: Keys = None,
        failures: str = "exclude",
        test: Literal["t", "rank"] = "t",
        fail_above: Optional[float] = None,
    ) -> pathlib.Path: ...

def run(
    sweep: Union[Sweep, str, os.PathLike[str], dict[str, Any]],
    out: Union[str, os.PathLike[str], None] = None,
    *,
    backend: Literal["auto", "gpu", "cpu", "cpu-ref"] = "auto",
    resume: bool = False,
    force: bool = False,
    shard: Optional[str] = None,
    batch: Optional[int] = None,
    progress: Union[None, bool, Callable[[int, int], object]] = None,
) -> Results:
    """Runs a sweep into `out` as `hfsweep run` does (a private temporary
    directory where None, removed with the Results or on failure). Inside a
    Slurm job array, without `shard`, it runs the task's shard. Ctrl-C
    stops it after the batch in flight, which is written, then raises
    KeyboardInterrupt; `progress` is None or True (the command's bar on
    standard error), False, or a callable given (trials done, trials)."""

def open(path: Union[str, os.PathLike[str]]) -> Results:
    """Opens a results directory, checking it as every command does."""

def fit(
    path: Union[str, os.PathLike[str]],
    *,
    model: Literal["paper", "delay", "judgment", "attention", "fatigue"] = "fatigue",
    models: bool = False,
) -> Table:
    """`hfsweep fit`'s table of a feedback log (docs/PEOPLE.md): one row
    per person and parameter, or with `models=True` per nested model."""
