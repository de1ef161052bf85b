"""Tests for ndfield/campaign/cluster.py: sizing the workers and their threads."""

from __future__ import annotations

import contextlib

import dask
import pytest
from distributed import Client, LocalCluster

from ndfield import exit_status
from ndfield.campaign import cluster
from ndfield.cli import main


def test_local_layout_never_oversubscribes(monkeypatch):
    monkeypatch.setattr(cluster, "usable_cores", lambda: 8)
    assert cluster.local_layout(rooms=20) == (8, 1)
    assert cluster.local_layout(rooms=3) == (3, 2)  # no idle workers, spare cores as threads
    assert cluster.local_layout(rooms=1) == (1, 8)
    assert cluster.local_layout(rooms=20, workers=2) == (2, 4)
    assert cluster.local_layout(rooms=20, workers=16) == (16, 1)
    with pytest.raises(ValueError, match="--workers"):
        cluster.local_layout(rooms=2, workers=0)


@contextlib.contextmanager
def open_local(dashboard_address: str = ":0"):
    """A two-worker in-process LocalCluster and its client."""
    with (
        LocalCluster(
            n_workers=2, threads_per_worker=1, processes=False, dashboard_address=dashboard_address
        ) as local,
        Client(local) as client,
    ):
        yield client


def test_task_threads_share_each_hosts_cores(monkeypatch):
    cores = cluster.usable_cores()
    with open_local() as client:
        assert cluster.task_threads(client) == max(1, cores // 2)


def test_unreachable_scheduler_is_named(tmp_path, capsys):
    path = tmp_path / "campaign.toml"
    path.write_text('[[rooms]]\nproject = "r"\nsite = "r/site.toml"\n')
    with dask.config.set({"distributed.comm.timeouts.connect": "1s"}):
        code = main(["campaign", str(path), "--scheduler", "tcp://127.0.0.1:9"])
    assert code == exit_status.FAILED
    assert "--scheduler tcp://127.0.0.1:9" in capsys.readouterr().err


def test_the_dashboard_is_served_and_its_address_given():
    from urllib.request import urlopen

    with open_local() as client:
        link = cluster.dashboard_link(client)
        assert link is not None and link.startswith("http://")
        port = client.scheduler_info()["services"]["dashboard"]
        assert link.endswith(f":{port}/status")
        # the status page answers (on this machine, whatever address the link names)
        with urlopen(f"http://127.0.0.1:{port}/status", timeout=30) as page:
            assert page.status == 200
