"""ikrl: reinforcement learning on planar N-joint inverse kinematics.

Importing the package registers the Gymnasium environment ``ikrl/PlanarArm-v0``
(single: ``gymnasium.make``; batched: ``gymnasium.make_vec(...,
vectorization_mode="vector_entry_point")``).
"""

import gymnasium

__version__ = "0.1.0"

ENV_ID = "ikrl/PlanarArm-v0"

if ENV_ID not in gymnasium.registry:
    # No max_episode_steps: the environment truncates at its own n_time_steps.
    gymnasium.register(
        id=ENV_ID,
        entry_point="ikrl.env:PlanarArmEnv",
        vector_entry_point="ikrl.env:PlanarArmVectorEnv",
    )
