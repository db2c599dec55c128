"""Scalars of a run: `metrics.csv` and TensorBoard, written after every chunk."""

import csv
from pathlib import Path

from tensorboardX import SummaryWriter


class RunLogger:
    """Rows of scalars keyed by environment steps; the CSV's columns are fixed by the first row."""

    def __init__(self, run_dir: Path, resume_from: int | None = None):
        """A fresh `metrics.csv`, or with `resume_from` (env steps of the restored checkpoint) the
        existing one, keeping its rows up to that step: rows logged after the checkpoint belong to
        training that the resumed run repeats."""
        self._path = Path(run_dir) / "metrics.csv"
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
        self._writer = SummaryWriter(str(Path(run_dir) / "tensorboard"))

    def log(self, row: dict[str, float]) -> None:
        if self._columns is None:
            self._columns = list(row)
            self._file.write(",".join(self._columns) + "\n")
        csv.DictWriter(self._file, self._columns, extrasaction="ignore").writerow(row)
        self._file.flush()
        step = int(row["env_steps"])
        for k, v in row.items():
            if k != "env_steps":
                self._writer.add_scalar(k, v, step)
        self._writer.flush()

    def close(self) -> None:
        self._file.close()
        self._writer.close()
