"""The offline HTML report of an averaging run (the standard library, numpy and ``addon.core``
only): ``write_report(out_dir, result, ...)`` writes ``report.html`` (inline CSS and SVG, nothing
fetched) and ``distances.csv``. ``html`` orders the sections (``sections/``, one module each),
``data`` reads the result, ``format`` the number rules, ``svg`` the chart primitives, ``page``
the skeleton, CSS and sort script; ``compare_page`` and ``index_page`` are the other pages.
"""
from .groups import bone_group, group_bones
from .html import write_report

__all__ = ["write_report", "group_bones", "bone_group"]
