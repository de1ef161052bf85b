"""A campaign of N synthetic rooms on 1 worker against 2 workers (``ndfield campaign``).

    python -m benchmarks.campaign                      # 8 rooms, 64x32, a March week
    python -m benchmarks.campaign --rooms 4 --size 32x16 --days 3 --epochs 3

The rooms come from :func:`ndfield.synthetic.campaign.write_synthetic_campaign`
(different orientation, window, size and latitude) and are generated once;
each layout then runs the whole campaign (train, predict the year, glare of
10 views, report) from scratch on a fresh :class:`distributed.LocalCluster`
through :func:`ndfield.campaign.runner.run_campaign`, the code behind
``ndfield campaign``:

* **1 worker x 2 threads**: one room at a time, torch and BLAS on both cores;
* **2 workers x 1 thread**: two rooms at a time, one core each.

Reported: the campaign's wall-clock time and the ratio, the mean seconds of
each step per room, the peak resident memory of each worker process, and the
data each room holds (inputs and outputs).  Per-room costs feed the
projection to 1,000 and 10,000 rooms in ``docs/benchmarks.md``.
"""

from __future__ import annotations

import argparse
import shutil
import statistics
import tempfile
import time
from collections import defaultdict
from datetime import date, timedelta
from pathlib import Path

from benchmarks.report import machine_line, markdown_table, update_section

LAYOUTS = ((1, 2), (2, 1))  # (workers, threads per task)
SMALL = "views = 10\nglare_size_px = 64\nfisheye_px = 64\nworst = 1\n"


def _campaign(root: Path, rooms: int, width_px: int, days: int, epochs: int) -> Path:
    from ndfield.synthetic.campaign import write_synthetic_campaign

    start = date(2026, 3, 1)
    path = write_synthetic_campaign(
        root,
        rooms,
        width_px=width_px,
        start=start,
        end=start + timedelta(days=days - 1),
        epochs=epochs,
    )
    path.write_text(path.read_text().replace("[defaults]\n", "[defaults]\n" + SMALL))
    return path


def _fresh_copy(source: Path, target: Path) -> Path:
    """The generated rooms without any output (panoramas, sites, weather, campaign file)."""
    shutil.rmtree(target, ignore_errors=True)
    shutil.copytree(source, target)
    return target / "campaign.toml"


def _run(path: Path, workers: int) -> tuple[float, list]:
    from ndfield.campaign.cluster import open_client
    from ndfield.campaign.config import read_campaign
    from ndfield.campaign.runner import run_campaign

    campaign = read_campaign(path)
    with open_client(rooms=len(campaign.rooms), workers=workers) as (client, threads):
        began = time.perf_counter()
        outcomes = run_campaign(campaign, client, threads, say=lambda line: None)
        seconds = time.perf_counter() - began
    failed = [o.error for o in outcomes if o.error]
    if failed:
        raise RuntimeError("; ".join(failed))
    return seconds, outcomes


def _folder_mb(path: Path) -> float:
    files = [path] if path.is_file() else [p for p in path.rglob("*") if p.is_file()]
    return sum(p.stat().st_size for p in files) / 2**20


def _data_per_room(campaign_path: Path) -> dict[str, float]:
    from ndfield.campaign.config import read_campaign

    sizes = defaultdict(list)
    for room in read_campaign(campaign_path).rooms:
        for name, sub in (
            ("panoramas (input)", "panoramas"),
            ("model", "model.ndmodel"),
            ("predictions", "predictions"),
            ("glare table", "glare"),
            ("report", "report"),
        ):
            sizes[name].append(_folder_mb(room.project / sub))
    return {name: statistics.mean(values) for name, values in sizes.items()}


def _layout_row(workers: int, threads: int, seconds: float, outcomes: list, base: float):
    peaks: dict[int, float] = {}
    for outcome in outcomes:
        for result in outcome.results:
            peaks[result.pid] = max(peaks.get(result.pid, 0.0), result.peak_rss_mb)
    per_step = defaultdict(list)
    for outcome in outcomes:
        for result in outcome.results:
            per_step[result.step].append(result.seconds)
    steps = [f"{statistics.mean(per_step[s]):.1f}" for s in ("train", "predict", "glare", "report")]
    room_s = sum(statistics.mean(v) for v in per_step.values())
    return [
        f"{workers} x {threads}",
        f"{seconds:.0f}",
        f"{base / seconds:.2f}x",
        f"{seconds / len(outcomes):.1f}",
        *steps,
        f"{room_s:.0f}",
        " / ".join(f"{peaks[p] / 1024:.2f}" for p in sorted(peaks)),
    ]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--rooms", type=int, default=8)
    parser.add_argument("--size", default="64x32", help="panorama size WxH")
    parser.add_argument("--days", type=int, default=7, help="captured days from March 1")
    parser.add_argument("--epochs", type=int, default=10)
    parser.add_argument("--note", default="", help="a sentence on how the run was made")
    parser.add_argument("--no-write", action="store_true", help="print, do not update the doc")
    args = parser.parse_args(argv)
    width = int(args.size.lower().split("x")[0])
    work = Path(tempfile.mkdtemp(prefix="ndfield-bench-campaign-"))
    try:
        began = time.perf_counter()
        source = _campaign(work / "generated", args.rooms, width, args.days, args.epochs)
        generate_s = time.perf_counter() - began
        rows, base, data = [], None, {}
        for workers, threads in LAYOUTS:
            path = _fresh_copy(source.parent, work / f"run-{workers}")
            seconds, outcomes = _run(path, workers)
            base = base or seconds
            row = _layout_row(workers, threads, seconds, outcomes, base)
            rows.append(row)
            data = _data_per_room(path)
            print(" | ".join(row), flush=True)
    finally:
        shutil.rmtree(work, ignore_errors=True)
    markdown = _markdown(args, rows, data, generate_s)
    print(markdown)
    if not args.no_write:
        update_section("campaign", markdown)
    return 0


def _markdown(args, rows, data, generate_s) -> str:  # noqa: ANN001
    header = [
        "workers x threads",
        "campaign [s]",
        "speed-up",
        "s per room",
        "train [s]",
        "predict [s]",
        "glare [s]",
        "report [s]",
        "room, all steps [s]",
        "peak RSS per worker [GB]",
    ]
    sizes = markdown_table(["per room", "MB"], [[name, f"{mb:.2f}"] for name, mb in data.items()])
    command = (
        f"python -m benchmarks.campaign --rooms {args.rooms} --size {args.size} "
        f"--days {args.days} --epochs {args.epochs}"
    )
    return f"""## Campaigns: many rooms on Dask (`benchmarks/campaign.py`)

Reproduce: `{command}`.
{machine_line()}
{args.note}

Rooms: {args.rooms} synthetic rooms (`ndfield synth-campaign`: orientation, window,
size and latitude differ), each captured from March 1 for {args.days} day(s) at
{args.size}, fitted with the default target (path gains, no network; `--epochs` only
matters for a campaign that names a network target); each room
predicts every daylight hour of the weather year, its glare table has 10 views at
64 px, then its report.  Generating the rooms took
{generate_s:.0f} s (not in the table).  Step seconds are the mean over rooms, as the
tasks measured them; "room, all steps" is their sum; peak RSS is each worker process's.

{markdown_table(header, rows)}

{sizes}
"""


if __name__ == "__main__":
    raise SystemExit(main())
