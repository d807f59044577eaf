"""The offline HTML report of an averaging run (pure Python + numpy; never imports ``bpy``).

``write_report(out_dir, result, images=None, title=None) -> Path`` writes
``out_dir/report.html`` (self-contained: inline CSS and SVG, no external files or URLs) and
``out_dir/distances.csv`` (takes x bones normalized DTW distances) from an ``AverageResult``
(see docs/CONTRACTS.md). See ``addon.report.html`` for what the page shows and how numbers
are rounded.
"""
from .html import bone_group, group_bones, render_report, write_distances_csv, write_report

__all__ = ["write_report", "render_report", "write_distances_csv", "group_bones", "bone_group"]
