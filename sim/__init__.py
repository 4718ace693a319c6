"""The simulated puppet (docs/architecture.md, "The simulated puppet"): the embedded default body.

``urdf`` generates the puppet's URDF from the skeleton (``configs/bodies/``), one revolute
joint per DOF; ``backend`` drives n puppets in one pybullet world through the Backend
protocol (registered as ``sim``); ``scene`` reads the worlds in ``configs/scenes/``;
``render`` writes headless videos; ``gui`` adds emotion sliders to pybullet's window.
Importing this package imports no pybullet: each module imports it when it first needs it.
"""
