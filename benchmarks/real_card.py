"""A real camera card: its brackets, and even- against odd-frame HDRs, ndfield vs OpenCV.

    python -m benchmarks.real_card CARD_FOLDER [--write]

Without ground truth, a bracket checks itself: the HDR merged from its even
frames and the HDR merged from its odd frames show the same scene, so over the
pixels well exposed (codes 31-219) in some frame of each half, away from the
edges, their ratio is one global scale wherever the merge is photometric.  The
spread of that ratio (median and p95 of ``|ratio / median − 1|``) is measured
for ndfield (its grouping, its response recovered from the card's first
bracket of three frames or more, measured exposures) and for OpenCV's Debevec
(``CalibrateDebevec`` on all the frames of the same bracket, ``MergeDebevec``
on each half, the EXIF times), on the same frames.

The card used for ``docs/benchmarks.md`` is the public one of
``github.com/dsoprea/bracketed-image-finder`` (``tests/assets/images``, GPL-2.0,
so it is not kept here): 15 JPEGs of a Sony DSC-RX100M6 shooting auto brackets
(0, −0.7, +0.7, −1.3, +1.3 EV) with auto-ISO, downsized to 200 × 113 px with
their EXIF kept.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import cv2
import numpy as np

from benchmarks.report import machine_line, markdown_table, update_section
from ndfield.capture.brackets import Bracket, group_brackets
from ndfield.capture.debevec1997 import response_debevec1997
from ndfield.capture.decode import load_frame
from ndfield.capture.exif import file_kind, read_shot
from ndfield.capture.merge import merge_bracket

#: Pixels within this share of the width or height of an edge are not compared.
EDGE_SHARE = 0.05
GOOD_CODES = (31, 219)


def card_brackets(card: Path) -> tuple[list[Bracket], list[str]]:
    """ndfield's brackets of the card and the problems it names."""
    files = sorted(p for p in card.rglob("*") if p.is_file() and file_kind(p))
    brackets, problems = group_brackets(read_shot(p) for p in files)
    return brackets, [f"{Path(p.path).name}: {p.reason}" for p in problems if p.path]


def _frames(bracket: Bracket) -> tuple[list[np.ndarray], list[float], list[float]]:
    """uint8 frames (exposure order), photographic exposures and EXIF times [s]."""
    frames = [load_frame(s.path, s).pixels for s in bracket.shots]
    return frames, bracket.relative_exposures, bracket.exposures_s


def _comparable(frames: list[np.ndarray]) -> np.ndarray:
    """Pixels well exposed in some frame of each half, away from the edges."""
    good = [np.all((f > GOOD_CODES[0]) & (f < GOOD_CODES[1]), axis=-1) for f in frames]
    ok = np.any(good[0::2], axis=0) & np.any(good[1::2], axis=0)
    h, w = ok.shape
    dy, dx = int(np.ceil(EDGE_SHARE * h)), int(np.ceil(EDGE_SHARE * w))
    ok[:dy], ok[h - dy :], ok[:, :dx], ok[:, w - dx :] = False, False, False, False
    return ok


def _spread(even: np.ndarray, odd: np.ndarray, ok: np.ndarray) -> tuple[float, float]:
    """Median and p95 of |ratio / median − 1| of the two HDRs' luminance [%]."""
    weights = np.array([0.2126, 0.7152, 0.0722])
    a, b = (np.asarray(x, np.float64)[ok] @ weights for x in (even, odd))
    keep = (a > 0) & (b > 0)
    ratio = a[keep] / b[keep]
    spread = np.abs(ratio / np.median(ratio) - 1.0)
    return 100 * float(np.median(spread)), 100 * float(np.percentile(spread, 95))


def even_odd(bracket: Bracket, response) -> dict[str, tuple[float, float]]:  # noqa: ANN001
    """Even/odd disagreement of ndfield's and OpenCV's merges of one bracket."""
    frames, exposures, times = _frames(bracket)
    ok = _comparable(frames)
    ours = [
        merge_bracket(frames[k::2], exposures[k::2], response=response).radiance for k in (0, 1)
    ]
    t = np.asarray(times, dtype=np.float32)
    curve = cv2.createCalibrateDebevec().process(frames, t)
    merger = cv2.createMergeDebevec()
    theirs = [merger.process(frames[k::2], t[k::2], curve)[..., ::-1] for k in (0, 1)]
    return {
        "ndfield": _spread(*ours, ok),
        "OpenCV Debevec": _spread(*theirs, ok),
        "pixels": (int(ok.sum()), 0),
    }


def _name(bracket: Bracket) -> str:
    return bracket.start_time.strftime("%Y-%m-%d %H:%M:%S")


def run(card: Path) -> tuple[str, str]:
    brackets, problems = card_brackets(card)
    rows_groups = [
        [_name(b), len(b.shots), ", ".join(Path(s.path).name for s in b.shots)] for b in brackets
    ]
    first = next(b for b in brackets if len(b.shots) >= 3)
    frames, exposures, _ = _frames(first)
    response = response_debevec1997(frames, exposures)
    rows = []
    for bracket in (b for b in brackets if len(b.shots) >= 4):
        result = even_odd(bracket, response)
        for name in ("ndfield", "OpenCV Debevec"):
            median, p95 = result[name]
            rows.append([_name(bracket), name, result["pixels"][0], f"{median:.1f}", f"{p95:.1f}"])
    groups = markdown_table(["bracket", "frames", "files"], rows_groups)
    agreement = markdown_table(
        ["bracket", "merge", "pixels compared", "median disagreement [%]", "p95 [%]"], rows
    )
    names = "\n".join(f"- {p}" for p in problems)
    return groups + "\n\nLeft out, with the reasons ingest gives:\n\n" + names, agreement


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("card", type=Path)
    parser.add_argument("--write", action="store_true", help="update docs/benchmarks.md")
    args = parser.parse_args(argv)
    groups, agreement = run(args.card)
    print(groups, "\n", agreement, sep="\n")
    if args.write:
        body = "\n\n".join(
            [
                "## A real camera card (benchmarks/real_card.py)",
                machine_line(),
                "Reproduce: `python -m benchmarks.real_card CARD --write`, CARD the 15 JPEGs "
                "of a Sony DSC-RX100M6 (auto brackets 0, -0.7, +0.7, -1.3, +1.3 EV, auto-ISO, "
                "200 x 113 px) in `tests/assets/images` of the public repository "
                "dsoprea/bracketed-image-finder (GPL-2.0, not kept here).",
                "The brackets ndfield finds (the camera shot three single frames, one "
                "bracket cut short after two frames, and two full brackets 8 s and 18 s "
                "later, within 67 s):",
                groups,
                "Even-frame HDR against odd-frame HDR of each bracket of four frames, over "
                "the pixels well exposed (codes 31-219) in some frame of each half, 5 % "
                "from the edges, up to one global scale.  ndfield: its response recovered "
                "from the card's first bracket of three frames or more, measured exposures; "
                "OpenCV: CalibrateDebevec on the bracket's frames, MergeDebevec on each half with "
                "the EXIF times.",
                agreement,
            ]
        )
        update_section("real-card", body)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
