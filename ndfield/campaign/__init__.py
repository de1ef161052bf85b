"""Campaigns: many rooms' steps as tasks on a Dask cluster, resumable and isolated per room.

``ndfield campaign CAMPAIGN.toml`` (see ``docs/campaign.md``) reads a
campaign file, runs each room's ``train``, ``predict``, ``glare`` and
``report`` steps on a :class:`distributed.LocalCluster` or an existing Dask
scheduler, skips the steps whose outputs are complete and current, and writes
the campaign report comparing the rooms.

Modules
-------
* :mod:`~ndfield.campaign.config` - the campaign file
* :mod:`~ndfield.campaign.stamps` - what each step ran on and wrote
* :mod:`~ndfield.campaign.steps` - one step of one room (the task)
* :mod:`~ndfield.campaign.cluster` - the LocalCluster or the scheduler to use
* :mod:`~ndfield.campaign.runner` - submitting the rooms and following them
* :mod:`~ndfield.campaign.summary` - the campaign report
"""
