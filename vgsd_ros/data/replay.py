"""The online replay buffer: whole fixed-length episodes, one skill each."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from vgsd_ros.data.atomic import atomic_write_bytes


class EpisodeReplay:
    """Ring buffer of episodes: obs (T+1) × D, actions T × A, one skill and one source (the robot
    that collected it, of a fleet; 0 for one robot) per episode, and with
    ``extra_dim`` E > 0, (T+1) × E values beside each episode's observations that the policy does
    not see (phase 3's task state: the kitchen's object joints, for a task's reward).

    Whole episodes make the k-step futures the intrinsic reward needs a plain index shift.
    """

    def __init__(
        self, capacity_steps: int, episode_length: int, obs_dim: int, action_dim: int, extra_dim: int = 0
    ) -> None:
        self.T = episode_length
        self.capacity = max(1, capacity_steps // episode_length)
        self.obs = np.zeros((self.capacity, self.T + 1, obs_dim), np.float32)
        self.action = np.zeros((self.capacity, self.T, action_dim), np.float32)
        self.skill = np.zeros(self.capacity, np.int64)
        self.source = np.zeros(self.capacity, np.int64)
        self.extra = np.zeros((self.capacity, self.T + 1, extra_dim), np.float32) if extra_dim else None
        self.size = 0
        self.added = 0  # episodes ever added: which slots hold new ones (FrozenRewardCache)
        self._next = 0

    def add_episode(
        self, obs: np.ndarray, action: np.ndarray, skill: int, extra: np.ndarray | None = None, source: int = 0
    ) -> None:
        if obs.shape[0] != self.T + 1 or action.shape[0] != self.T:
            raise ValueError(
                f"episode: expected {self.T + 1} observations and {self.T} actions, got {obs.shape[0]} and "
                f"{action.shape[0]}"
            )
        if (extra is None) != (self.extra is None) or (extra is not None and extra.shape != self.extra.shape[1:]):
            expected = "none" if self.extra is None else f"{self.extra.shape[1]} × {self.extra.shape[2]}"
            raise ValueError(
                f"episode: expected {expected} extra values, got {'none' if extra is None else extra.shape}"
            )
        if extra is not None:
            self.extra[self._next] = extra
        self.obs[self._next] = obs
        self.action[self._next] = action
        self.skill[self._next] = skill
        self.source[self._next] = source
        self._next = (self._next + 1) % self.capacity
        self.size = min(self.size + 1, self.capacity)
        self.added += 1

    @property
    def num_steps(self) -> int:
        return self.size * self.T

    def sample(
        self, batch: int, nstep: int, future: int, rng: np.random.Generator, history: int = 0
    ) -> dict[str, np.ndarray]:
        """Transitions with everything an n-step intrinsic-reward update needs.

        ``obs_seq`` holds x_t … x_{t+n}; ``future_seq`` the x_{t+i+k} (clipped at the episode end)
        for the forward value term of each of the n rewards, ``past_seq`` the x_{t+i+1−k}
        (clipped at the start) for the causal one; ``future_t`` and ``past_t`` (B × n) are their time
        indices in episode ``episode``. With ``history`` h, ``history_seq``
        (B × n+1 × h × D, for h > 1) holds the h states up to each of x_t … x_{t+n} (clipped at the start);
        with extra values, ``extra_seq`` (B × n+1 × E) those beside x_t … x_{t+n}.
        """
        ep = rng.integers(self.size, size=batch)
        t = rng.integers(0, self.T - nstep + 1, size=batch)
        steps = t[:, None] + np.arange(nstep + 1)[None]
        fut = np.minimum(steps[:, :nstep] + future, self.T)
        past = np.maximum(steps[:, 1:] - future, 0)
        out = (
            {}
            if history <= 1
            else {  # a one-state window is obs_seq itself
                "history_seq": self.obs[
                    ep[:, None, None], np.maximum(steps[:, :, None] - np.arange(history - 1, -1, -1), 0)
                ]
            }
        )
        if self.extra is not None:
            out["extra_seq"] = self.extra[ep[:, None], steps]
        return out | {
            "obs_seq": self.obs[ep[:, None], steps],
            "future_seq": self.obs[ep[:, None], fut],
            "past_seq": self.obs[ep[:, None], past],
            "action": self.action[ep, t],
            "skill": self.skill[ep],
            "episode": ep,
            "t": t,
            "future_t": fut,
            "past_t": past,
        }

    def save(self, path: str | Path) -> None:
        """The episodes, oldest first, to ``path`` (written atomically), for a run to continue
        (phase 2's; extra values are phase 3's, which keeps no replay, and are not saved)."""
        order = self.recent_episodes(self.size)[::-1]
        atomic_write_bytes(
            Path(path),
            lambda f: np.savez(
                f,
                obs=self.obs[order],
                action=self.action[order],
                skill=self.skill[order],
                source=self.source[order],
                added=self.added,
            ),
        )

    @classmethod
    def load(cls, path: str | Path, room_steps: int, max_steps: int) -> "EpisodeReplay":
        """The episodes saved in ``path``, in a replay with room for ``room_steps`` more and at
        most ``max_steps`` in all (the newest kept, if they do not fit); a ValueError naming the
        file if it is not one."""
        try:
            with np.load(path, allow_pickle=False) as z:
                obs, action, skill, added = z["obs"], z["action"], z["skill"], int(z["added"])
                source = z["source"] if "source" in z else np.zeros_like(skill)  # saved before fleets
        except (OSError, ValueError, KeyError) as exc:
            raise ValueError(f"replay {path}: not a saved replay ({type(exc).__name__}: {exc})") from None
        saved_steps = action.shape[0] * action.shape[1]
        replay = cls(min(max_steps, saved_steps + room_steps), action.shape[1], obs.shape[2], action.shape[2])
        keep = slice(-replay.capacity, None)
        for o, a, k, r in zip(obs[keep], action[keep], skill[keep], source[keep]):
            replay.add_episode(o, a, int(k), source=int(r))
        replay.added = max(added, replay.added)
        return replay

    def recent_episodes(self, count: int) -> np.ndarray:
        """Indices of the ``count`` newest episodes (all of them when ``count`` ≤ 0)."""
        n = self.size if count <= 0 else min(count, self.size)
        return (self._next - 1 - np.arange(n)) % self.capacity

    def sample_pairs(
        self, batch: int, horizon: int, rng: np.random.Generator, recent: int = 0
    ) -> dict[str, np.ndarray]:
        """Agent (x_t, x_{t+Δ}) pairs with their skills, from the ``recent`` newest episodes."""
        ep = rng.choice(self.recent_episodes(recent), size=batch)
        t = rng.integers(0, self.T, size=batch)
        tf = np.minimum(t + rng.integers(1, horizon + 1, size=batch), self.T)
        return {"x": self.obs[ep, t], "x_future": self.obs[ep, tf], "skill": self.skill[ep], "episode": ep}
