"""``ndfield campaign CAMPAIGN.toml``: every room's steps on a Dask cluster, and the summary."""

from __future__ import annotations

import argparse

from ndfield.commands.common import Number


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "campaign",
        help="run train, predict, glare and report for every room of a campaign file on Dask",
        description=(
            "Run the steps of every room listed in a campaign file (see docs/campaign.md) "
            "as tasks on dask.distributed: a LocalCluster sized to this machine, or a "
            "running scheduler with --scheduler.  Steps whose outputs are complete and "
            "match their inputs are skipped; a room that fails is named and the others "
            "finish (exit status 3).  Writes CAMPAIGN/summary/index.html and summary.csv."
        ),
    )
    parser.add_argument("campaign", help="campaign file (TOML)")
    where = parser.add_mutually_exclusive_group()
    where.add_argument(
        "--workers",
        type=Number(int, 1, 10_000),
        help="LocalCluster worker processes (default: one per core, at most one per room)",
    )
    where.add_argument(
        "--scheduler", metavar="ADDRESS", help="a running Dask scheduler, e.g. tcp://host:8786"
    )
    parser.add_argument(
        "--task-threads",
        type=Number(int, 1, 1024),
        help="threads per task (default: the cores of a worker's host / its task slots)",
    )
    parser.set_defaults(handler=run)


def _problems(outcomes) -> list[str]:  # noqa: ANN001 - list of RoomOutcome
    return [outcome.error for outcome in outcomes if outcome.error is not None]


def run(args: argparse.Namespace) -> int:
    import sys

    from ndfield import exit_status
    from ndfield.campaign.cluster import dashboard_link, open_client
    from ndfield.campaign.config import CampaignError, read_campaign
    from ndfield.campaign.runner import run_campaign
    from ndfield.campaign.summary import summarize_room, write_campaign_summary
    from ndfield.cli import CliError

    try:
        campaign = read_campaign(args.campaign)
    except CampaignError as error:
        raise CliError(str(error)) from None
    try:
        with open_client(
            rooms=len(campaign.rooms), workers=args.workers, scheduler=args.scheduler
        ) as (client, threads):
            threads = args.task_threads or threads
            link = dashboard_link(client)
            workers = len(client.scheduler_info(n_workers=-1)["workers"])
            print(
                f"[campaign] {len(campaign.rooms)} rooms x {len(campaign.steps)} steps on "
                f"{workers} workers, {threads} threads per task"
                + (f"; dashboard: {link}" if link else "")
            )
            outcomes = run_campaign(campaign, client, threads)
    except OSError as error:
        where = f"--scheduler {args.scheduler}" if args.scheduler else "LocalCluster"
        raise CliError(f"{where}: {error}") from None
    summaries = [summarize_room(o.room, o.error) for o in outcomes]
    index = write_campaign_summary(summaries, campaign.summary_dir)
    problems = _problems(outcomes)
    for problem in problems:
        print(f"ndfield campaign: {problem}", file=sys.stderr)
    skipped = sum(outcome.skipped for outcome in outcomes)
    print(
        f"[campaign] {len(outcomes) - len(problems)} of {len(outcomes)} rooms done "
        f"({skipped} already up to date); summary: {index}"
    )
    if not problems:
        return exit_status.OK
    return exit_status.FAILED if len(problems) == len(outcomes) else exit_status.PROBLEMS
