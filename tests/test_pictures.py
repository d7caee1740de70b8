"""Pictures and animations: the force-field command and the GIF writer."""
import gymnasium as gym
import numpy as np
from PIL import Image

from logpush_env.animation import record_episode, write_gif
from logpush_env.cli import main


def test_forcefield_command_writes_a_png_whose_forces_fall_with_distance_and_grow_with_rho(tmp_path, capsys):
    main(["forcefield", "--preset", "box", "--rho", "1e-2", "1e-3", "--grid", "21", "--out", str(tmp_path)])
    path = tmp_path / "forcefield_box.png"
    with Image.open(path) as image:
        assert image.format == "PNG" and image.size[0] > 400
    import json

    summary = json.loads(capsys.readouterr().out)
    profiles = {float(k): v for k, v in summary["force_along_x_axis_N"].items()}
    for rho, profile in profiles.items():
        distances = sorted(profile, key=float)
        forces = [profile[d] for d in distances]
        assert len(forces) >= 4
        assert all(a > b for a, b in zip(forces, forces[1:])), (rho, forces)
    weak, strong = profiles[1e-3], profiles[1e-2]
    assert all(strong[d] > weak[d] for d in weak)


def test_gif_writer_writes_a_readable_animation(tmp_path):
    """Frames of their own colours (one palette for all of them): each comes back as it went in."""
    frames = [np.full((32, 32, 3), (i * 40, 255 - i * 30, (i * 97) % 256), np.uint8) for i in range(12)]
    path = write_gif(frames, tmp_path / "a.gif")
    with Image.open(path) as gif:
        assert gif.format == "GIF" and gif.n_frames == 12
        for i, frame in enumerate(frames):
            gif.seek(i)
            assert np.abs(np.asarray(gif.convert("RGB")).astype(int) - frame).max() <= 2, i


def test_record_episode_from_actions_and_from_a_policy(tmp_path):
    env = gym.make("logpush_env/PushBox-v0", render_mode="rgb_array", max_episode_steps=6)
    path, info = record_episode(env, tmp_path / "actions.gif", actions=np.zeros((4, 2)), seed=0)
    with Image.open(path) as gif:
        assert gif.n_frames == 5  # reset + 4 steps
    def toward_the_x_axis(obs):  # never still, so no two frames are alike (GIF merges equal frames)
        return np.array([0.0, 1.0 if obs[1] < 0 else -1.0])

    path, _ = record_episode(env, tmp_path / "policy.gif", policy=toward_the_x_axis, seed=0)
    with Image.open(path) as gif:
        assert gif.n_frames == 7  # reset + 6 steps, then the time limit
    assert "coverage" in info


def test_a_long_panel_title_puts_the_outcome_on_its_own_line():
    from agents.compare.plots import panel_title

    assert panel_title("iLQR MPC: success in 92 steps") == "iLQR MPC: success in 92 steps"
    long = panel_title("student of shac selected, randomised: success in 85 steps")
    assert long == "student of shac selected, randomised:\nsuccess in 85 steps"
