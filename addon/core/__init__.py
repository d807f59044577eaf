"""The numpy core of Average Actions (no ``bpy``, no ``mathutils``)."""
