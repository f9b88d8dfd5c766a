"""Catalogue batches: every animation (and face) of a folder encoded, adapted to device
profiles and previewed, as tasks on a Dask cluster, with a resumable manifest.

``catalogue.scan`` finds the inputs, ``plan.build_plan`` makes the task graph, ``tasks.execute``
runs one task (on a worker), ``manifest`` keeps the rows and ``runner.run_batch`` drives Dask.
"""
