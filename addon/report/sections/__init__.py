"""The report's sections, one module each: ``section(d: ReportData) -> str`` (HTML)."""
