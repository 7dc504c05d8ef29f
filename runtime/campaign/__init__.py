"""Campaigns (SPEC §10): many closed loops differing in swept or sampled inputs, run on Dask.

``spec`` reads a campaign file and turns sample i into a scenario; ``execute`` runs chunks of
samples (serially or on a dask.distributed cluster) into ``runs.parquet``; ``figures`` draws and
summarises the rows; ``cli`` is ``ftsmc campaign``.
"""
