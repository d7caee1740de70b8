"""The comparison's method names, by group (light: no JAX, so that the report reads them too)."""
RL_METHODS = (("ppo", False), ("ppo", True), ("sac", False), ("sac", True))
PLANNER_NAMES = ("planner open-loop", "planner MPC")  # IPOPT (the transcription)
SHOOTING_NAMES = ("iLQR MPC", "MPPI")  # on the differentiable step
GLOBAL_NAMES = ("global planner",)  # an RRT on the smoothed step, tracked by iLQR MPC (planners.global_rrt)
RL_NAMES = tuple(f"{algo}{'+curriculum' if curriculum else ''}" for algo, curriculum in RL_METHODS)
LONG_RL_NAMES = ("ppo 10M",)  # PPO's full-budget sweep, where one is stored (push-T)
COMPILED_RL_NAMES = ("ppo compiled", "sac compiled")  # PPO and SAC compiled with the env (rejax)
FIRST_ORDER_NAMES = ("shac", "shac 128 copies", "shac 16M", "shac 16M, margin", "shac 16M, margin, randomised",
                     "shac 16M, margin, chosen at 0.97", "shac 16M, margin, chosen on drawn models",
                     "shac 16M, tracking, chosen near-hard", "shac 16M, tracking, surrogate step",
                     "shac 16M, tracking, chosen near-hard, seeds 5-9", "shac 16M, margin, chosen near-hard",
                     "shac 16M, margin, chosen near-hard, seeds 5-9")  # learning through the smoothed step
IMITATION_NAMES = ("bc", "dagger", "diffusion")
TEACHER_NAMES = ("dagger student", "dagger student pixels", "dagger student gym pixels", "diffusion teacher",
                 "diffusion teacher pixels", "student of shac best", "student of shac best, randomised",
                 "student of shac best, noise", "student of shac selected, randomised",
                 "student of near-hard shac, randomised", "student of ilqr", "pixel student of shac best",
                 "pixel student of near-hard shac, randomised",
                 "pixel student of ilqr", "pose reader + selected student", "pose reader + near-hard student",
                 "keypoint reader + selected student", "keypoint reader + near-hard student")  # imitation of a teacher (agents.teaching)
METHOD_NAMES = (PLANNER_NAMES + SHOOTING_NAMES + GLOBAL_NAMES + RL_NAMES + LONG_RL_NAMES + COMPILED_RL_NAMES + FIRST_ORDER_NAMES + IMITATION_NAMES
                + TEACHER_NAMES)
METHOD_GROUPS = {"all": METHOD_NAMES, "planner": PLANNER_NAMES, "shooting": SHOOTING_NAMES, "global": GLOBAL_NAMES,
                 "rl": RL_NAMES + LONG_RL_NAMES + COMPILED_RL_NAMES, "first_order": FIRST_ORDER_NAMES, "imitation": IMITATION_NAMES,
                 "teacher": TEACHER_NAMES}
