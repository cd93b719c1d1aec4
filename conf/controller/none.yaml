# Open loop: the gripper follows its plan, no posture correction.
name: none
