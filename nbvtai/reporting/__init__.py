"""Reporting: evaluation reports and what is made from them.

``reports`` (the report's JSON and CSV files and their summary), ``tables`` (``nbv table``), ``compare`` (a
rerun's reports against the committed record's, ``nbv table --against``), ``plotting``
(coverage curves and learning curves), ``show`` (pictures of an episode) and ``preview`` (a thumbnail grid
of a dataset).
"""
