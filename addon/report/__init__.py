"""The offline HTML pages (standard library, numpy and ``addon.core`` only): ``write_report``
(``html``), ``compare_page`` and ``index_page``; ``format`` the number rules, ``svg`` the charts."""
from .groups import bone_group, group_bones
from .html import write_report

__all__ = ["write_report", "group_bones", "bone_group"]
