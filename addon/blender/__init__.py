"""Everything of Average Actions that touches ``bpy``: reading actions, baking, the operator, the
sidebar panel and the batch runs. ``registration`` registers it all."""
