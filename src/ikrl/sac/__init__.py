"""Soft Actor-Critic for the planar-arm IK task (thesis Sec. 3.3, Alg. 1, Table 9.3).

Modules, SB3-like in their split and CleanRL-like in their reading:

* ``config``     -- :class:`SACConfig`, every hyperparameter (Table 9.3 defaults);
* ``policies``   -- the :class:`Actor` interface, :class:`GaussianActor`, :class:`TwinQ` critics;
* ``critic_features`` -- :class:`NextEndEffector` (the kinematics) and :class:`LearnedNextEndEffector` (a forward
  model learned from replay): what critics may see besides (s, a), the end effector the action leads to;
* ``latent_actors`` -- :class:`LatentActor` (frozen VAE decoder), :class:`SuperActor` (frozen regressor);
* ``buffer``     -- :class:`ReplayBuffer`, seeded numpy ring buffers with a seed axis (one seed: S = 1);
* ``optim``      -- Adam over a member axis (one member: a flat buffer), and on the temperature;
* ``agent``      -- :class:`SACAgent` and its ``update`` (eqs. 3.20-3.27), :class:`NonFiniteError`;
* ``train``      -- :func:`train_sac` and the episode loop (:class:`SACTrainer`), the readable reference;
* ``loop``       -- what both trainers share: the history row, the non-finite guard, the driver;
* ``checkpoint`` -- :func:`save_checkpoint`, :func:`load_checkpoint`, :func:`policy_from_checkpoint`;
* ``stacked``, ``population`` -- S seeds as one batched agent and its trainer (``train_population``);
* ``numpy_acting`` -- the actors' forward passes in numpy, which the training loops act with.

Typical use::

    from ikrl.sac import SACConfig, train_sac, policy_from_checkpoint
    from ikrl.evaluate import evaluate_policy

    result = train_sac(SACConfig.thesis(n_episodes=200), n_joints=2, seed=0, checkpoint="sac.pt")
    evaluation = evaluate_policy(policy_from_checkpoint("sac.pt", expected_n_joints=2), 2)
"""

from ikrl.sac.agent import STATS, NonFiniteError, SACAgent, UpdateStats
from ikrl.sac.buffer import Batch, ReplayBuffer
from ikrl.sac.checkpoint import Checkpoint, load_checkpoint, policy_from_checkpoint, save_checkpoint
from ikrl.sac.config import SCHEDULES, THESIS_TARGET_ENTROPY, SACConfig
from ikrl.sac.latent_actors import LatentActor, SuperActor, frozen_model_actor_factory
from ikrl.sac.loop import TrainingResult, runtime
from ikrl.sac.policies import (
    ACTOR_TYPES,
    Actor,
    DeterministicPolicy,
    EnsembleMLP,
    GaussianActor,
    SquashedGaussian,
    TwinQ,
    register_actor,
    squashed_gaussian_log_prob,
    tanh_log_abs_det_jacobian,
)
from ikrl.sac.train import SACTrainer, train_sac

__all__ = [
    "ACTOR_TYPES",
    "SCHEDULES",
    "STATS",
    "THESIS_TARGET_ENTROPY",
    "Actor",
    "Batch",
    "Checkpoint",
    "DeterministicPolicy",
    "EnsembleMLP",
    "GaussianActor",
    "LatentActor",
    "NonFiniteError",
    "ReplayBuffer",
    "SACAgent",
    "SACConfig",
    "SACTrainer",
    "SquashedGaussian",
    "SuperActor",
    "TrainingResult",
    "TwinQ",
    "UpdateStats",
    "frozen_model_actor_factory",
    "load_checkpoint",
    "policy_from_checkpoint",
    "register_actor",
    "runtime",
    "save_checkpoint",
    "squashed_gaussian_log_prob",
    "tanh_log_abs_det_jacobian",
    "train_sac",
]
