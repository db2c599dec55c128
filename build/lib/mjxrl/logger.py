"""Scalars of a run: `metrics.csv` and TensorBoard event files, written after every chunk."""

import csv
import math
from pathlib import Path

from tensorboardX import SummaryWriter


class RunLogger:
    """Rows of scalars keyed by environment steps; the CSV's columns are fixed by the first row.

    A value that is NaN (an episode metric of a chunk in which no episode ended) is written as an
    empty CSV cell and left out of TensorBoard: the curves show a gap, not a zero.
    """

    def __init__(self, csv_path: Path, tensorboard_dir: Path, resume_from: int | None = None):
        """A fresh CSV, or with `resume_from` (env steps of the restored checkpoint) the existing
        one, keeping its rows up to that step: rows logged after the checkpoint belong to training
        that the resumed run repeats."""
        self._path = Path(csv_path)
        self._columns: list[str] | None = None
        kept: list[dict] = []
        if resume_from is not None and self._path.exists():
            with self._path.open(newline="") as f:
                reader = csv.DictReader(f)
                self._columns = list(reader.fieldnames or []) or None
                kept = [r for r in reader if int(float(r["env_steps"])) <= resume_from]
        self._file = self._path.open("w", newline="")
        if self._columns:
            self._file.write(",".join(self._columns) + "\n")
            csv.DictWriter(self._file, self._columns).writerows(kept)
        self._writer = SummaryWriter(str(tensorboard_dir))

    def log(self, row: dict[str, float]) -> None:
        if self._columns is None:
            self._columns = list(row)
            self._file.write(",".join(self._columns) + "\n")
        cells = {k: ("" if isinstance(v, float) and math.isnan(v) else v) for k, v in row.items()}
        csv.DictWriter(self._file, self._columns, extrasaction="ignore").writerow(cells)
        self._file.flush()
        step = int(row["env_steps"])
        for k, v in row.items():
            if k != "env_steps" and not (isinstance(v, float) and math.isnan(v)):
                self._writer.add_scalar(k, v, step)
        self._writer.flush()

    def close(self) -> None:
        self._file.close()
        self._writer.close()
