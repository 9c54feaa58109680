"""lerobot-iris: the IRIS cinema robot arm as a LeRobot plugin.

LeRobot's CLIs import this package (through the ``lerobot_robot_iris`` shim) on every start, ``lerobot-train``
included, so importing it must stay cheap: it registers configuration classes only. MuJoCo, pyserial, cameras and
torch models are imported where they are used (a robot's ``connect()``, an env's constructor, a policy's model).
"""

__version__ = "0.1.0"
