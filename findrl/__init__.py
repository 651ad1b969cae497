"""findrl: multimodal reinforcement learning for robots collaborating with humans.

An implementation of the system of "Multimodal Reinforcement Learning for Robots Collaborating
with Humans" (Mehri Shervedani et al.): a robot helper (HEL) and a person (ELD) find an object
together by speech, pointing and haptic-ostensive actions.
"""

__version__ = "0.1.0"
