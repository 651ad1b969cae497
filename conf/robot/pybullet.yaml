# A simulated room in pybullet, built from the task config: a KUKA arm points, opens the drawer
# and the cabinet door, takes objects out and shows them; the hand camera's PNGs go to image_dir
# (inside the run folder).
defaults:
  - schema_robot
  - _self_

backend: pybullet
