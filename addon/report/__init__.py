"""The offline HTML report of an averaging run (pure Python + numpy; never imports ``bpy``).

``write_report(out_dir, result, images=None, title=None, orders=None) -> Path`` writes
``out_dir/report.html`` (self-contained: inline CSS and SVG, no external files or URLs) and
``out_dir/distances.csv`` (takes x bones normalized DTW distances) from an ``AverageResult``
(see docs/CONTRACTS.md).

=================  ===========================================================================
``html``           ``render_report`` / ``write_report``: the sections in page order
``data``           ``ReportData.from_result(result, orders)``: what the page shows, typed
``format``         number formatting and escaping (the rounding rules)
``groups``         body part of a bone by its name and the hierarchy
``sections/``      one module a section (summary, Table 1, Fig. 9, takes, convergence,
                   whole-body, spread, Euler angles, key frames)
``page``           the HTML skeleton, CSS and the sort script
``csv``            ``distances.csv``
``svg``            chart primitives (plot frames, polylines, colour scale, legends)
``thin``           fewer points for long plot lines (LTTB), breaks kept, no new jumps
``euler``          Euler curves of the averages and takes, unwrapped consistently
=================  ===========================================================================

Size: long Euler lines are thinned to a point budget for the whole section and the spread map
to a cell budget, so 100 bones x 500 frames x 10 takes stays under 3 MB (about 2.7 MB).

The report reads only ``addon.core``, the standard library and numpy.
"""
from .groups import bone_group, group_bones
from .html import render_report, write_report

__all__ = ["write_report", "render_report", "group_bones", "bone_group"]
