"""Pictures of one episode: real-speed videos, the episode's table, figure and video."""

import json

import gymnasium as gym
import numpy as np
import pandas as pd
import pytest

from experiments.evaluation import episode, heldout
from rehab_env.env import RehabArmEnv
from rehab_env.human import HumanProfile

SHORT = {"waypoints": [[0.5, 0.0], [0.45, 0.0]], "durations": [1.0]}  # a 1 s task: few frames


def video_props(path):
    """(frames, fps, duration in s) of an mp4, read back with imageio's ffmpeg plugin."""
    iio = pytest.importorskip("imageio.v3")
    pytest.importorskip("imageio_ffmpeg")
    meta = iio.immeta(path, plugin="FFMPEG")
    frames = sum(1 for _ in iio.imiter(path, plugin="FFMPEG"))
    return frames, meta["fps"], meta["duration"]


@pytest.mark.slow  # ffmpeg encodes a video in a subprocess
@pytest.mark.parametrize("action_rate", [10.0, 5.0])
def test_record_video_plays_at_the_simulations_speed(tmp_path, action_rate):
    pytest.importorskip("moviepy")
    env = RehabArmEnv(task=SHORT, action_rate=action_rate, render_mode="rgb_array", width=64, height=64)
    assert env.metadata["render_fps"] == pytest.approx(1.0 / env.action_dt) == pytest.approx(action_rate)
    assert RehabArmEnv.metadata["render_fps"] == 10  # the class keeps the default rate's value
    folder = tmp_path / "video"
    rec = gym.wrappers.RecordVideo(env, str(folder), episode_trigger=lambda _: True, disable_logger=True)
    rec.reset(seed=0)
    steps, done = 0, False
    while not done:
        _, _, terminated, truncated, _ = rec.step(np.zeros(2, np.float32))
        steps, done = steps + 1, terminated or truncated
    rec.close()
    (path,) = folder.glob("*.mp4")
    frames, fps, duration = video_props(path)
    simulated = steps * env.action_dt
    # a frame at reset and one per step; moviepy may drop the last (its duration n / fps rounds down)
    assert steps == env.n_steps and steps <= frames <= steps + 1
    assert fps == pytest.approx(action_rate)
    assert abs(duration - simulated) <= 1.0 / fps + 0.02  # within one frame (+ the header's 10 ms)


def test_run_writes_a_finite_table_and_a_figure(tmp_path):
    paths = episode.run("constant:100", None, tmp_path, seed=0)
    assert set(paths) == {"csv", "meta", "png"}
    df = episode.load(paths["csv"])
    env = RehabArmEnv()
    assert len(df) == env.n_steps == 100
    assert df.time.iloc[-1] == pytest.approx(env.task.total_time)
    assert (df.safety_stop == "").all() and (df.stop_penalty == 0).all()  # the monitor did not stop it
    assert np.isfinite(df.drop(columns="safety_stop").to_numpy(float)).all()
    assert np.allclose(df.robot_stiffness_x, 100.0) and np.allclose(
        df.reward, df.reward_power + df.reward_error - df.stop_penalty
    )
    meta = json.loads(paths["meta"].read_text())
    assert meta["rows"] == 100 and meta["config"]["units"]["interaction_force"].startswith("N")
    assert paths["png"].read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and paths["png"].stat().st_size > 20_000
    s = episode.summary(df)
    assert len(s) == 1 and np.isfinite(s.to_numpy(float)).all() and s.safety_stops[0] == 0
    rms = 1000 * np.sqrt((df.tracking_error_x**2 + df.tracking_error_y**2).mean())
    assert (
        s.tracking_rms_mm[0] == pytest.approx(rms)
        and s.peak_force_N[0] > 0
        and s.episode_return[0] == pytest.approx(df.reward.sum())
    )


@pytest.mark.slow  # ffmpeg encodes a video in a subprocess
def test_run_video_has_a_frame_per_step_at_real_speed(tmp_path):
    paths = episode.run(
        "constant:100", "participation:0", tmp_path, seed=0, video=True, task=SHORT, width=64, height=64
    )
    frames, fps, duration = video_props(paths["mp4"])
    rows = len(pd.read_csv(paths["csv"]))
    assert rows == 10 and frames == rows + 1 and fps == 10
    assert abs(duration - rows * 0.1) <= 1.0 / fps + 0.02


def test_force_arrow_is_drawn_into_the_scene():
    passive = {"stiffness": 300.0, "intent_gain": 0.0}  # holds the start: about 3 N after 2 s
    env = RehabArmEnv(render_mode="rgb_array", width=128, height=128, human=passive)
    env.reset(seed=0)
    for _ in range(20):
        env.step(np.ones(2, np.float32))

    def red(frame):
        return int(np.sum((frame[..., 0] > 180) & (frame[..., 1] < 90) & (frame[..., 2] < 90)))

    plain = env.render()
    ngeom = env._renderer.scene.ngeom
    env.scene_callback = episode.force_arrow(env, scale=0.1)  # 10 cm per N: a 30 cm arrow
    arrow = env.render()
    assert env._renderer.scene.ngeom == ngeom + 2  # the arrow and the plan's marker
    assert np.linalg.norm(env.plant.interaction_force()) > 1.0
    assert red(plain) == 0 and red(arrow) > 10
    env.close()


def test_humans_by_name_index_file_and_dict(tmp_path):
    person = heldout.load()[3]
    expected = HumanProfile.from_dict(person["profile"])
    file = tmp_path / "person.json"
    file.write_text(json.dumps(person["profile"]))
    for form in (person["id"], 3, "3", str(file), person, person["profile"]):
        assert episode.resolve_human(form)[1] == expected
    assert episode.resolve_human(None)[1] == RehabArmEnv().default_human
    assert episode.resolve_human("participation:0.5")[1].stiffness[0] > 0


@pytest.mark.parametrize("bad", ["nobody", "999", "participation:2", "missing.json"])
def test_a_bad_human_raises_listing_the_valid_names(tmp_path, bad):
    with pytest.raises(ValueError) as err:
        episode.run("constant:100", bad, tmp_path / "out", seed=0)
    assert bad.split(":")[0] in str(err.value)
    if bad == "nobody":
        for name in ("in_distribution-00", "in_distribution-29", "ood_effort_drop-09", "participation:P"):
            assert name in str(err.value)
    assert not (tmp_path / "out").exists()  # refused before anything is written
