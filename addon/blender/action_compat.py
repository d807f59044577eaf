"""The one place that knows how the Action API differs between Blender versions.

- 4.2/4.3: legacy actions: ``action.fcurves`` and ``action.groups``.
- 4.4+:    slotted (layered) actions: ``action.slots``, ``action.layers[i].strips[j]``, one
           channelbag per slot holding the F-curves and groups; the object says which slot it
           uses through ``obj.animation_data.action_slot``. ``action.fcurves`` still exists in
           4.4/4.5 as a proxy for the first slot.
- 5.0:     ``Action.fcurves`` and ``Action.groups`` are gone.

Everything else in ``addon.blender`` reads and writes F-curves through these functions.
"""
import bpy

_ACTION_PROPS = bpy.types.Action.bl_rna.properties
HAS_SLOTS = "slots" in _ACTION_PROPS
HAS_LEGACY_FCURVES = "fcurves" in _ACTION_PROPS


def active_action(obj):
    """The action assigned to ``obj`` (None when it has none)."""
    ad = getattr(obj, "animation_data", None)
    return ad.action if ad is not None else None


def _slot_of(obj, action):
    """The slot of ``action`` that ``obj`` is animated by (slotted actions only)."""
    ad = getattr(obj, "animation_data", None)
    if ad is not None and ad.action == action:
        slot = getattr(ad, "action_slot", None)
        if slot is not None:
            return slot
    return None


def _channelbags(action, slot=None):
    for layer in action.layers:
        for strip in layer.strips:
            if getattr(strip, "type", "KEYFRAME") != "KEYFRAME":
                continue
            if slot is not None:
                bag = strip.channelbag(slot)
                if bag is not None:
                    yield bag
            else:
                yield from strip.channelbags


def iter_fcurves(obj_or_action, action=None):
    """Yield the F-curves that animate an object (through its assigned action and slot), or, when
    given an Action, every F-curve of that action (all slots)."""
    if isinstance(obj_or_action, bpy.types.Action):
        act, slot = obj_or_action, None
    else:
        act = action if action is not None else active_action(obj_or_action)
        if act is None:
            return
        slot = _slot_of(obj_or_action, act) if HAS_SLOTS else None
    if HAS_SLOTS:
        if slot is None and not isinstance(obj_or_action, bpy.types.Action):
            # An object with an action but no slot assigned is not animated by it; fall back
            # to the first slot so an unassigned but keyed action can still be read.
            slots = list(act.slots)
            slot = slots[0] if slots else None
            if slot is None:
                return
        yield from (fc for bag in _channelbags(act, slot) for fc in bag.fcurves)
    else:
        yield from act.fcurves


def fcurve_map(obj):
    """``{(data_path, array_index): fcurve}`` for the F-curves animating ``obj``."""
    return {(fc.data_path, fc.array_index): fc for fc in iter_fcurves(obj)}


def ensure_action(obj, name):
    """Create a new action called ``name``, assign it to ``obj`` (with a slot on 4.4+) and
    return it."""
    action = bpy.data.actions.new(name)
    if obj.animation_data is None:
        obj.animation_data_create()
    obj.animation_data.action = action
    if HAS_SLOTS:
        slot = obj.animation_data.action_slot
        if slot is None:
            slot = action.slots.new(id_type="OBJECT", name=obj.name)
            obj.animation_data.action_slot = slot
        layer = action.layers[0] if len(action.layers) else action.layers.new("Layer")
        if not len(layer.strips):
            layer.strips.new(type="KEYFRAME")
    return action


def _channelbag_for_writing(action, obj):
    slot = _slot_of(obj, action)
    if slot is None:
        raise RuntimeError(f"action '{action.name}' is not assigned to '{obj.name}' with a slot")
    strip = action.layers[0].strips[0]
    return strip.channelbag(slot, ensure=True)


def new_fcurve(action, obj, data_path, index, group=None):
    """Create an F-curve in ``action`` for ``obj`` (the action must be assigned to ``obj``, see
    ``ensure_action``), optionally in the channel group ``group``."""
    if HAS_SLOTS:
        bag = _channelbag_for_writing(action, obj)
        fc = bag.fcurves.new(data_path, index=index)
        if group:
            grp = bag.groups.get(group)
            if grp is None:
                grp = bag.groups.new(group)
            fc.group = grp
        return fc
    if group:
        return action.fcurves.new(data_path, index=index, action_group=group)
    return action.fcurves.new(data_path, index=index)


def keyframe_count(obj):
    """Number of keyframe points over every F-curve animating ``obj``."""
    return sum(len(fc.keyframe_points) for fc in iter_fcurves(obj))


def slot_identifier(obj):
    """The identifier of the slot ``obj`` is animated by (None before 4.4, or without one)."""
    ad = getattr(obj, "animation_data", None)
    slot = getattr(ad, "action_slot", None) if ad is not None else None
    return slot.identifier if slot is not None else None


def fcurves_for_slot(action, identifier=None):
    """The F-curves of ``action`` for the slot called ``identifier`` (every slot when None, or
    the legacy list before 4.4)."""
    if HAS_SLOTS:
        slot = None
        if identifier is not None:
            slot = next((s for s in action.slots if s.identifier == identifier), None)
        if slot is not None:
            return [fc for bag in _channelbags(action, slot) for fc in bag.fcurves]
        return [fc for bag in _channelbags(action) for fc in bag.fcurves]
    return list(action.fcurves)


def assign(obj, action, identifier=None):
    """Make ``obj`` play ``action`` (through the slot called ``identifier`` on 4.4+)."""
    ad = obj.animation_data or obj.animation_data_create()
    ad.action = action
    if HAS_SLOTS and identifier:
        for s in action.slots:
            if s.identifier == identifier:
                ad.action_slot = s
                break


def replace_keys(fcurve, frames, values):
    """Replace every key of ``fcurve`` by LINEAR keys at ``frames`` with ``values``."""
    kp = fcurve.keyframe_points
    while len(kp):
        kp.remove(kp[-1], fast=True)
    n = len(frames)
    kp.add(n)
    co = [0.0] * (2 * n)
    co[0::2], co[1::2] = list(map(float, frames)), list(map(float, values))
    kp.foreach_set("co", co)
    kp.foreach_set("interpolation", [1] * n)  # LINEAR
    fcurve.update()
