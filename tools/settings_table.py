"""Print the README's settings tables from addon/core/options.py (the one declaration).

    python tools/settings_table.py        # markdown, as in the README's "Settings" section

tests/cli/test_readme_settings.py checks that the README holds exactly this text.
"""
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from addon.core.options import AverageOptions, CompareOptions, RenderOptions, settings_of  # noqa: E402


def _default(s, default) -> str:
    if default is None:
        return s.none_label or "none"
    if isinstance(default, bool):
        return "on" if default else "off"
    return f"{default:g}" if isinstance(default, float) else str(default)


def _flag(name, s, default) -> str:
    if s.cli == "":
        return ""
    if isinstance(default, bool):
        return f"`--no-{name.replace('_', '-')}`" if default else f"`--{name.replace('_', '-')}`"
    return f"`{s.cli or '--' + name.replace('_', '-')}`"


def table(cls) -> str:
    rows = ["| setting | panel | default | allowed | meaning |", "| --- | --- | --- | --- | --- |"]
    for name, (s, default, _kind) in settings_of(cls).items():
        allowed = ", ".join(f"`{v}`" for v in s.values) if s.choices else (s.describe_range() or "on / off")
        unit = f" {s.unit}" if s.unit and not s.choices and default is not None and not isinstance(default, bool) else ""
        panel = (s.label + (" (Advanced)" if s.advanced else "")) if s.panel else "-"
        rows.append(f"| {_flag(name, s, default) or name} | {panel} | {_default(s, default)}{unit} | "
                    f"{allowed} | {s.help} |")
    return "\n".join(rows)


def tables() -> str:
    return "\n\n".join([
        "Averaging (`python -m addon.cli`, the sidebar's Settings and Advanced):", table(AverageOptions),
        "Rendering (`--render`, the sidebar's Render panel):", table(RenderOptions),
        "Comparing (`python -m addon.cli compare`):", table(CompareOptions),
    ])


if __name__ == "__main__":
    print(tables())
