"""Gymnasium registration of the LogPush ids (done when ``logpush_env`` is imported)."""
import gymnasium

ENV_IDS = {
    "logpush_env/PushT-v0": "pusht",
    "logpush_env/PushTNoRot-v0": "pusht_norot",
    "logpush_env/PushBox-v0": "box",
    "logpush_env/PushTGym-v0": "pusht_gym",  # calibrated to gym-pusht
}
MAX_EPISODE_STEPS = 300
GYM_PUSHT_ID = "logpush_env/GymPushT-v0"  # gym-pusht stepped through the bridge (``logpush_env.gym_pusht``)
HARD_ID = "logpush_env/PushTHard-v0"  # push-T (``pusht``), each reset the hard task of its seed (``hard_tasks``)


def register_envs() -> None:
    """Register every id once (importing twice is harmless)."""
    for env_id, preset in ENV_IDS.items():
        if env_id in gymnasium.registry:
            continue
        gymnasium.register(
            id=env_id,
            entry_point="logpush_env.env:LogPushEnv",
            vector_entry_point="logpush_env.vector_env:make_vector_env",
            kwargs={"preset": preset},
            max_episode_steps=MAX_EPISODE_STEPS,
        )
    if HARD_ID not in gymnasium.registry:
        gymnasium.register(id=HARD_ID, entry_point="logpush_env.env:LogPushEnv",
                           kwargs={"preset": "pusht", "hard": True}, max_episode_steps=MAX_EPISODE_STEPS)
    if GYM_PUSHT_ID not in gymnasium.registry:  # gym-pusht is imported when the env is made
        gymnasium.register(id=GYM_PUSHT_ID, entry_point="logpush_env.gym_pusht:GymPushTEnv",
                           max_episode_steps=MAX_EPISODE_STEPS)
