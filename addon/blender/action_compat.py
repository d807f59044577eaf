"""The one place that knows how the Action API differs between Blender versions.

- 4.2/4.3: legacy actions: ``action.fcurves`` and ``action.groups``.
- 4.4+:    slotted actions: ``action.slots``, ``action.layers[i].strips[j]``, one channelbag per
           slot holding the F-curves and groups; ``obj.animation_data.action_slot`` says which
           slot the object uses.
- 5.0:     ``Action.fcurves`` and ``Action.groups`` are gone.
"""
import bpy
import numpy as np

HAS_SLOTS = "slots" in bpy.types.Action.bl_rna.properties


def active_action(obj):
    """The action assigned to ``obj`` (None when it has none)."""
    ad = getattr(obj, "animation_data", None)
    return ad.action if ad is not None else None


def slot_identifier(obj):
    """The identifier of the slot ``obj`` is animated by (None before 4.4, or without one)."""
    slot = getattr(getattr(obj, "animation_data", None), "action_slot", None)
    return slot.identifier if slot is not None else None


def fcurves_for_slot(action, identifier=None):
    """The F-curves of ``action`` for the slot called ``identifier`` (every slot when there is
    none of that name; the legacy list before 4.4)."""
    if not HAS_SLOTS:
        return list(action.fcurves)
    slot = next((s for s in action.slots if s.identifier == identifier), None)
    return [fc for layer in action.layers for strip in layer.strips if strip.type == "KEYFRAME"
            for bag in ([strip.channelbag(slot)] if slot is not None else strip.channelbags)
            if bag is not None for fc in bag.fcurves]


def iter_fcurves(obj):
    """The F-curves animating ``obj``: its action's, through its slot (else the first slot, so
    that a keyed action without an assigned slot can still be read)."""
    action = active_action(obj)
    if action is None:
        return []
    slot = (obj.animation_data.action_slot or next(iter(action.slots), None)) if HAS_SLOTS else None
    return fcurves_for_slot(action, getattr(slot, "identifier", None))


def fcurve_map(obj):
    """``{(data_path, array_index): fcurve}`` for the F-curves animating ``obj``."""
    return {(fc.data_path, fc.array_index): fc for fc in iter_fcurves(obj)}


def keyframe_count(obj):
    """Number of keyframe points over every F-curve animating ``obj``."""
    return sum(len(fc.keyframe_points) for fc in iter_fcurves(obj))


def ensure_action(obj, name):
    """A new action called ``name`` assigned to ``obj`` (with a slot, a layer and a strip on 4.4+)."""
    action = bpy.data.actions.new(name)
    ad = obj.animation_data or obj.animation_data_create()
    ad.action = action
    if HAS_SLOTS:
        if ad.action_slot is None:
            ad.action_slot = action.slots.new(id_type="OBJECT", name=obj.name)
        layer = action.layers[0] if len(action.layers) else action.layers.new("Layer")
        if not len(layer.strips):
            layer.strips.new(type="KEYFRAME")
    return action


def new_fcurve(action, obj, data_path, index, group=None):
    """A new F-curve of ``action`` (assigned to ``obj``, see ``ensure_action``), in the channel
    group ``group`` when given."""
    if not HAS_SLOTS:
        return action.fcurves.new(data_path, index=index, action_group=group or "")
    slot = obj.animation_data.action_slot if obj.animation_data.action == action else None
    if slot is None:
        raise RuntimeError(f"action '{action.name}' is not assigned to '{obj.name}' with a slot")
    bag = action.layers[0].strips[0].channelbag(slot, ensure=True)
    fc = bag.fcurves.new(data_path, index=index)
    if group:
        fc.group = bag.groups.get(group) or bag.groups.new(group)
    return fc


def assign(obj, action, identifier=None):
    """Make ``obj`` play ``action`` (through the slot called ``identifier`` on 4.4+)."""
    ad = obj.animation_data or obj.animation_data_create()
    ad.action = action
    slot = next((s for s in action.slots if s.identifier == identifier), None) if HAS_SLOTS else None
    if slot is not None:
        ad.action_slot = slot


def replace_keys(fcurve, frames, values):
    """Replace every key of ``fcurve`` by LINEAR keys at ``frames`` with ``values``."""
    co = np.empty((len(frames), 2), dtype=np.float32)
    co[:, 0], co[:, 1] = frames, values
    kp = fcurve.keyframe_points
    kp.clear()
    kp.add(len(co))
    kp.foreach_set("co", co.ravel())
    kp.foreach_set("interpolation", [1] * len(co))  # LINEAR
    fcurve.update()
