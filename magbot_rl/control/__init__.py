"""The control layer: the set-point planner and the action maps that turn normalised actions into commands."""
