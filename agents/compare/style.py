"""One colour, one marker and one display name per method, the same in every figure.

The comparison's older IPOPT names (``planner MPC``, ``planner open-loop``) are aliases of
``IPOPT MPC`` and ``IPOPT open-loop``: stored results that use them draw and read the same."""
from __future__ import annotations

DISPLAY = {"planner open-loop": "IPOPT open-loop", "planner MPC": "IPOPT MPC"}
_TAB20 = ("#1f77b4", "#aec7e8", "#ff7f0e", "#ffbb78", "#2ca02c", "#98df8a", "#d62728", "#ff9896",
          "#9467bd", "#c5b0d5", "#8c564b", "#c49c94", "#e377c2", "#f7b6d2", "#7f7f7f", "#bcbd22")
STYLES = {  # display name -> (colour, marker): planners squares and diamonds, learners circles and triangles
    "IPOPT open-loop": (_TAB20[1], "D"),
    "IPOPT MPC": (_TAB20[0], "s"),
    "iLQR MPC": (_TAB20[2], "s"),
    "MPPI": (_TAB20[3], "D"),
    "global planner": ("#e7ba52", "s"),
    "ppo": (_TAB20[4], "o"),
    "ppo+curriculum": (_TAB20[5], "o"),
    "ppo 10M": (_TAB20[15], "o"),
    "ppo compiled": ("#006d2c", "o"),  # PPO and SAC compiled with the env: darker than SB3's
    "sac": (_TAB20[6], "v"),
    "sac compiled": ("#a50f15", "v"),
    "sac+curriculum": (_TAB20[7], "v"),
    "shac": (_TAB20[8], "^"),
    "SHAC": (_TAB20[8], "^"),
    "bc": (_TAB20[10], "P"),
    "dagger": (_TAB20[11], "X"),
    "diffusion": (_TAB20[12], "*"),
    "dagger student": ("#17becf", "X"),  # imitation of the SHAC teacher: tab10's cyan and olive, tab20c's greys
    "dagger student pixels": ("#9edae5", "X"),
    "dagger student gym pixels": ("#393b79", "X"),
    "diffusion teacher": ("#dbdb8d", "*"),
    "diffusion teacher pixels": ("#637939", "*"),
    "shac 128 copies": ("#5254a3", "^"),
    "shac 16M": ("#8c6d31", "^"),
    "shac 16M, margin": ("#e7cb94", "v"),
    "shac 16M, margin, randomised": ("#d6616b", "v"),
    "shac 16M, margin, chosen at 0.97": ("#b5cf6b", "v"),
    "shac 16M, margin, chosen on drawn models": ("#31a354", "<"),
    "shac 16M, tracking, chosen near-hard": ("#3182bd", ">"),
    "shac 16M, tracking, surrogate step": ("#e6550d", ">"),
    "shac 16M, tracking, chosen near-hard, seeds 5-9": ("#6baed6", ">"),
    "shac 16M, margin, chosen near-hard": ("#fdae6b", "v"),
    "shac 16M, margin, chosen near-hard, seeds 5-9": ("#fdd0a2", "v"),
    "student of shac best": ("#6b6ecf", "P"),  # the fifth stage's students: tab20b's blues, greens, reds
    "student of shac best, randomised": ("#8ca252", "P"),
    "student of shac best, noise": ("#bd9e39", "P"),
    "student of shac selected, randomised": ("#e7969c", "D"),
    "student of near-hard shac, randomised": ("#a55194", "D"),
    "pose reader + selected student": ("#7b4173", "P"),
    "pose reader + near-hard student": ("#756bb1", "D"),
    "keypoint reader + selected student": ("#ce6dbd", "P"),
    "keypoint reader + near-hard student": ("#e7298a", "D"),
    "pixel student of shac best": ("#9c9ede", "P"),
    "pixel student of near-hard shac, randomised": ("#de9ed6", "D"),
    "student of ilqr": ("#ad494a", "P"),
    "pixel student of ilqr": ("#843c39", "P"),
}
OTHER = (_TAB20[14], "o")


def display_name(method: str) -> str:
    """The name a figure or table shows for ``method``."""
    return DISPLAY.get(method, method)


def style(method: str) -> dict:
    """matplotlib keywords ``color`` and ``marker`` of ``method`` (an alias or a display name)."""
    color, marker = STYLES.get(display_name(method), OTHER)
    return {"color": color, "marker": marker}
