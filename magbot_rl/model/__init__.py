"""The model layer: constants with their sources, tile layouts, kinematics and the MuJoCo scene builder."""
