"""findrl: multimodal reinforcement learning for robots collaborating with humans.

An implementation of the system of "Multimodal Reinforcement Learning for Robots Collaborating
with Humans" (Mehri Shervedani et al.): a robot helper (HEL) and a person (ELD) find an object
together by speech, pointing and haptic-ostensive actions.
"""

__version__ = "0.1.0"


def _register_gymnasium() -> None:
    """Register ``findrl/Find-v0`` (cheap: gymnasium imports the env only on ``make``)."""
    try:
        import gymnasium
    except ImportError:  # gymnasium is a dependency, but the rest of findrl works without it
        return
    if "findrl/Find-v0" not in gymnasium.registry:
        gymnasium.register(id="findrl/Find-v0", entry_point="findrl.experiment.gym_env:FindGymEnv")


_register_gymnasium()
