"""Run a campaign's rooms as tasks on a Dask cluster, room by room isolated.

Every step of every room is one task; a room's steps are chained (predict
waits for train ...), rooms are independent.  A step that fails stops its
room only: its later steps are not run, the other rooms go on, and the
room is named with the failing step and the cause.  A worker that dies
mid-task (killed, out of memory) is replaced by the nanny and the scheduler
runs its task again elsewhere (Dask's ``distributed.scheduler.allowed-failures``
times, 3 by default); a task that keeps killing workers fails its room with
Dask's ``KilledWorker``.

Public objects
--------------
* :class:`RoomOutcome` - what happened to one room
* :func:`run_campaign` - submit every room's steps and wait for them
"""

from __future__ import annotations

import dataclasses
import uuid
from collections.abc import Callable, Sequence

from ndfield.campaign.config import Campaign, RoomSpec
from ndfield.campaign.steps import StepResult, run_step

__all__ = ["RoomOutcome", "run_campaign"]


@dataclasses.dataclass
class RoomOutcome:
    """What happened to one room.

    Attributes
    ----------
    room : RoomSpec
    results : list of StepResult
        Steps that finished (run or skipped), in order.
    error : str or None
        The failing step's message (names the room and the step).
    """

    room: RoomSpec
    results: list[StepResult] = dataclasses.field(default_factory=list)
    error: str | None = None

    @property
    def skipped(self) -> bool:
        """True when every step was already done."""
        return self.error is None and all(r.skipped for r in self.results)


def _submit_room(client, room: RoomSpec, steps: Sequence[str], threads: int, runner, run: str):  # noqa: ANN001
    futures, previous = [], ()
    for step in steps:
        key = f"{step}-{room.name}-{run}"
        future = client.submit(runner, step, room, threads, *previous, run=run, key=key, pure=False)
        futures.append(future)
        previous = (future,)
    return futures


def _error_text(room: RoomSpec, step: str, error: BaseException) -> str:
    text = str(error)
    if text.startswith(f"{room.name}: "):
        return text
    return f"{room.name}: {step}: {type(error).__name__}: {text}"  # e.g. KilledWorker


def run_campaign(
    campaign: Campaign,
    client,  # noqa: ANN001 - distributed.Client
    threads: int = 1,
    *,
    say: Callable[[str], None] = print,
    runner: Callable[..., StepResult] = run_step,
) -> list[RoomOutcome]:
    """Run every room's steps on ``client``'s cluster; return one outcome per room.

    Parameters
    ----------
    campaign : Campaign
        Rooms and steps.
    client : distributed.Client
        A connected client (see :func:`ndfield.campaign.cluster.open_client`).
    threads : int
        Threads each task may use [-].
    say : callable
        Receives one progress line per finished step.
    runner : callable
        The task: ``runner(step, room, threads, *after, run=RUN_ID) -> StepResult``
        (:func:`~ndfield.campaign.steps.run_step`; tests wrap it).

    Returns
    -------
    list of RoomOutcome
        In the campaign's room order.
    """
    from distributed import as_completed

    run = uuid.uuid4().hex[:12]
    outcomes = {room.name: RoomOutcome(room) for room in campaign.rooms}
    where: dict[str, tuple[RoomSpec, str]] = {}
    futures = []
    for room in campaign.rooms:
        submitted = _submit_room(client, room, campaign.steps, threads, runner, run)
        for step, future in zip(campaign.steps, submitted, strict=True):
            where[future.key] = (room, step)
            futures.append(future)
    total, done = len(futures), 0
    finished_rooms = 0
    try:
        for future in as_completed(futures):
            room, step = where[future.key]
            outcome = outcomes[room.name]
            done += 1
            if future.status == "finished":
                result = future.result()
                outcome.results.append(result)
                note = "up to date" if result.skipped else f"done in {result.seconds:.1f} s"
            elif outcome.error is None:
                outcome.error = _error_text(room, step, future.exception())
                note = f"FAILED: {outcome.error}"
            else:
                continue  # a later step of a room that already failed
            if outcome.error is not None or len(outcome.results) == len(campaign.steps):
                finished_rooms += 1
            say(
                f"[campaign] {done}/{total} steps, {finished_rooms}/{len(outcomes)} rooms | "
                f"{room.name} {step}: {note}"
            )
    except BaseException:
        client.cancel(futures)
        raise
    for outcome in outcomes.values():
        order = {step: i for i, step in enumerate(campaign.steps)}
        outcome.results.sort(key=lambda r: order[r.step])
    return [outcomes[room.name] for room in campaign.rooms]
