"""Checks of the MuJoCo physics against independent references.

``modes`` and ``ringdown``: the robot's modes at rest, linearised and rung down, against a
rigid-body closed form. ``drake_model`` builds the robot of a
:class:`~stickslip_mj.physics.params.Preset` as a Drake MultibodyPlant and runs it with the
project's drive; ``cross_engine`` measures drive points on both engines and the exact Coulomb
reference. Importing those two without Drake (the optional ``[validate]`` extra) raises a
:class:`~stickslip_mj.core.errors.UserError` naming the install command. Nothing outside this
package imports Drake.
"""
