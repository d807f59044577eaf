"""The sidebar's properties are the core's settings: same defaults, ranges, choices and help."""
import pytest

from tests.data_paths import import_or_require  # noqa: E402

bpy = import_or_require("bpy", "BPY")

from addon.blender import properties  # noqa: E402
from addon.core.options import AverageOptions, RenderOptions, settings_of  # noqa: E402


@pytest.mark.parametrize("cls,group", [(AverageOptions, properties.AverageActionsSettings),
                                       (RenderOptions, properties.AverageActionsRenderSettings)])
def test_properties_match_the_options(registered, cls, group):
    rna = group.bl_rna.properties
    for name, (s, default, _kind) in settings_of(cls).items():
        if not s.panel:
            assert name not in rna.keys(), name
            continue
        p = rna[name]
        assert p.name == s.label, name
        assert s.help[:20].lower() in p.description.lower(), name
        if s.choices:
            assert [i.identifier for i in p.enum_items] == list(s.values), name
            assert p.default == default, name
        elif p.type == "BOOLEAN":
            assert p.default == default, name
        else:
            assert p.default == pytest.approx(default or 0), name
            if s.minimum is not None:
                assert p.hard_min == pytest.approx(s.minimum), name
            if s.maximum is not None:
                assert p.hard_max == pytest.approx(s.maximum), name


def test_panel_values_give_the_core_defaults(clean):
    settings = bpy.context.scene.average_actions
    assert settings.to_options() == AverageOptions().validated()
    assert bpy.context.scene.average_actions_render.to_options() == RenderOptions().validated()
    settings.band = 0.1
    settings.mode = "whole-body"
    opts = settings.to_options(fps=30)
    assert opts.band == pytest.approx(0.1) and opts.mode == "whole-body" and opts.fps == 30
