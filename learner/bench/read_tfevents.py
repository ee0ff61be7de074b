"""Reads a learner run's TensorBoard event file with TensorBoard's own loader and prints each
tag's step count and last value: an independent check of learner/src/tensorboard.rs.

    pip install tensorboard
    python3 learner/bench/read_tfevents.py out/train/hierarchical
"""
import glob
import sys

from tensorboard.backend.event_processing.event_accumulator import EventAccumulator


def main(run_dir: str) -> None:
    files = sorted(glob.glob(f"{run_dir}/events.out.tfevents.*"))
    if not files:
        sys.exit(f"no event file in {run_dir}")
    acc = EventAccumulator(files[-1], size_guidance={"scalars": 0})
    acc.Reload()
    tags = acc.Tags()["scalars"]
    print(f"{files[-1]}: {len(tags)} scalar tags")
    for tag in sorted(tags):
        events = acc.Scalars(tag)
        last = events[-1]
        print(f"{tag:48s} {len(events):5d} steps, last step {last.step:5d} value {last.value:.6g}")


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "out/train/hierarchical")
