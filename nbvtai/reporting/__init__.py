"""Reporting: evaluation reports and what is made from them.

``reports`` (the report's JSON and gzip CSV files), ``tables`` (``nbv table``), ``compare`` (a rerun's
reports against the committed record's, ``nbv table --against``), ``plotting`` (coverage curves and learning
curves), ``show`` (an episode replayed and drawn, ``nbv show``), ``viewer`` (the same as one interactive 3D
page, ``nbv show --html``), ``export`` (an episode's point cloud, trajectory and grid, ``nbv eval --export``),
``preview`` (a thumbnail grid of a dataset) and ``docs`` (the study pages rendered from the records,
``nbv docs``).
"""
