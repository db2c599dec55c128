"""Scalars of a run: `metrics.csv` and TensorBoard, written after every chunk."""

import csv
from pathlib import Path

from tensorboardX import SummaryWriter


class RunLogger:
    """Rows of scalars keyed by environment steps; the CSV's columns are fixed by the first row."""

    def __init__(self, run_dir: Path, append: bool = False):
        self._path = Path(run_dir) / "metrics.csv"
        self._columns: list[str] | None = None
        if append and self._path.exists():
            with self._path.open() as f:
                header = f.readline().strip()
            self._columns = header.split(",") if header else None
        self._file = self._path.open("a" if append else "w", newline="")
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
