"""The platform's three degrees of freedom, named once: the pose's coordinates and the motions they are.

The pose is x = [z, φ, θ] (the paper's generalized coordinates, docs/model.md): the pivot's
height and the deck's roll and pitch angles, in m and rad, named as the columns of
``timeseries.csv`` and a scenario's ``axis``. The same three as motions, heave, roll and pitch,
name the ``[workspace]`` and ``[safety]`` bounds and the cueing's axes.
"""

POSE_NAMES = ("z", "phi", "theta")  # x = [z, φ, θ]
POSE_UNITS = ("m", "rad", "rad")
DOF_NAMES = ("heave", "roll", "pitch")  # the motions of z, φ and θ
