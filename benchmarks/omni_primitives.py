"""The primitives table, then its best cells as the shipped policy bundles.

    python benchmarks/omni_primitives.py [--scale gpu|cpu|smoke] [--runs DIR] [--out DIR] [--library DIR]
                                         [--replace]

Runs (or continues) `python -m mjxrl.reproduce table=primitives scale=SCALE` (the one way to train and
evaluate a paper table), then for each row the table evaluated, takes its seed of the highest success
(then the lowest mean distance error) and writes it as a bundle (`mjxrl.policies.save`) to
`--library/<row>` where the row's bundle is missing, or with `--replace` where the cell's success and
largest excursion off the straight line are at least as good as those recorded in the bundle's
`meta.json` (one that records no excursion: any) and its mean error is too or is within the table's
goal, `GOAL_CM` (navigation checks the footprint at every step: a swing matters more than a
millimetre at the end) (the default
library, `mjxrl/bundles/`, is where `mjxrl.primitives.load(row)` and `navigate` find them). Prints what
it kept and why; writes nothing else.
"""

import json
import sys
from pathlib import Path

from mjxrl import runtime  # noqa: E402

runtime.configure()  # before any JAX computation: XLA flags, matmul precision

# isort: split
from mjxrl import distributed, policies, reproduction  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
GOAL_CM = 1.0  # the primitives table's goal for a row's mean distance error (issue 41)


def _figures(cell: dict) -> tuple[float, float] | None:
    e = cell.get("evaluation") or {}
    if e.get("success_rate") is None or e.get("dist_err_cm") is None:
        return None
    return float(e["success_rate"]), float(e["dist_err_cm"])


def _excursion(cell: dict) -> float:
    """The cell's largest excursion (cm) off a move's straight line, any primitive and run; inf unknown."""
    value = (cell.get("evaluation") or {}).get("worst_excursion_cm")
    return float("inf") if value is None else float(value)


def main() -> int:
    import argparse

    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--scale", choices=["gpu", "cpu", "smoke"], default="gpu")
    parser.add_argument("--runs", type=Path, default=Path("runs"))
    parser.add_argument("--out", type=Path, default=Path("outputs/tables"))
    parser.add_argument("--library", type=Path, default=ROOT / "mjxrl" / "bundles")
    parser.add_argument("--replace", action="store_true", help="replace a bundle the new cell is as good as")
    args = parser.parse_args()
    record = reproduction.reproduce(
        reproduction.ReproduceArgs(table="primitives", scale=args.scale, runs=args.runs, out=args.out),
        distributed.console(),
    )
    best: dict[str, tuple[tuple[float, float], dict]] = {}
    for cell in record["cells"]:
        figures = _figures(cell)
        if figures is None:
            continue
        key = (figures[0], -figures[1])
        if cell["row"] not in best or key > best[cell["row"]][0]:
            best[cell["row"]] = (key, cell)
    for row, ((success, neg_err), cell) in sorted(best.items()):
        target = args.library / row
        meta_path = target / "meta.json"
        old = json.loads(meta_path.read_text()) if meta_path.is_file() else None
        if old is not None and not args.replace:
            print(f"{row}: {target} exists; kept (--replace to replace it where the new cell is as good)")
            continue
        swing = _excursion(cell)
        if old is not None and not (
            success >= old.get("success_rate", 0.0)
            and (-neg_err <= old.get("dist_err_cm", float("inf")) or -neg_err <= GOAL_CM)
            and swing <= old.get("worst_excursion_cm", float("inf"))
        ):
            print(
                f"{row}: kept {target} (success {old.get('success_rate')}, {old.get('dist_err_cm')} cm, excursion "
                f"{old.get('worst_excursion_cm', 'unrecorded')} cm) over the cell's {success:.3f}, {-neg_err:.2f} cm, "
                f"{swing:.1f} cm"
            )
            continue
        policies.save(Path(cell["run_dir"]), target)
        meta = json.loads(meta_path.read_text())
        meta.update(
            success_rate=success,
            dist_err_cm=-neg_err,
            worst_excursion_cm=swing,
            source=f"python -m mjxrl.reproduce table=primitives scale={args.scale}, row {row}, seed {cell['seed']}",
        )
        meta_path.write_text(json.dumps(meta, indent=2) + "\n")
        print(f"{row}: wrote {target} (success {success:.3f}, {-neg_err:.2f} cm, seed {cell['seed']})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
