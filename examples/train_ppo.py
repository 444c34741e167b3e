"""Train Stable-Baselines3 PPO on `SwarmEnv` through `eospp.env.BoxActions`.

    pip install "eospp[env]" stable-baselines3     # brings torch (the CPU wheel will do)
    python examples/train_ppo.py [--scenario obstacle-blocking] [--steps 2048] [--n-steps 2048]

`BoxActions` turns the swarm's Dict action (a speed level and a heading per UAV) into one
normalised Box (speed and heading per UAV in [−1, 1]; `--control velocity` for velocities)
and flattens the observation rows, with running normalisation, so PPO's `MlpPolicy` takes
the environment as it is. The script learns for `--steps` environment steps (one rollout
of `--n-steps` by default: 2,048 steps, a few minutes on two CPU cores with the PPO defaults
otherwise), then flies one greedy episode of seed 0 and prints its return and outcome next
to the `eospp` planner's on the same world (`eospp.env.planner_policy`). 2,048 steps is a
smoke run, not a trained policy: expect a negative return; the scores to beat are in
docs/environments.md.
"""

from __future__ import annotations

import argparse

import eospp.env
from eospp.optimizers.budget import Budget


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="obstacle-blocking")
    parser.add_argument("--steps", type=int, default=2048, help="learning steps (default 2048)")
    parser.add_argument("--n-steps", type=int, default=2048,
                        help="PPO's rollout length (default 2048, SB3's)")
    parser.add_argument("--control", default="speed-heading",
                        choices=[c.value for c in eospp.env.Control])
    parser.add_argument("--max-steps", type=int, default=200,
                        help="episode truncation (default 200 steps)")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    from stable_baselines3 import PPO
    from stable_baselines3.common.logger import Logger

    env = eospp.env.BoxActions(eospp.env.SwarmEnv(args.scenario, max_steps=args.max_steps),
                               args.control, normalize=True)
    model = PPO("MlpPolicy", env, n_steps=args.n_steps, batch_size=min(64, args.n_steps),
                seed=args.seed, verbose=0, device="cpu")
    # SB3's default logger makes a directory under the temporary folder on every learn();
    # this example prints its own summary and writes nothing.
    model.set_logger(Logger(folder=None, output_formats=[]))
    model.learn(total_timesteps=args.steps)
    env.update = False  # evaluate with the statistics learnt
    obs, info = env.reset(seed=0)
    total, done = 0.0, False
    while not done:
        action, _ = model.predict(obs, deterministic=True)
        obs, reward, terminated, truncated, info = env.step(action)
        total += float(reward)
        done = terminated or truncated
    expert, expert_info = eospp.env.run_episode(
        eospp.env.SwarmEnv(args.scenario, max_steps=args.max_steps),
        eospp.env.planner_policy("eospp", Budget(generations=20)), seed=0)
    print(f"PPO after {model.num_timesteps} steps: return {total:.1f}, "
          f"{info['outcome']} after {info['step']} steps")
    print(f"eospp planner (20 generations): return {expert:.1f}, "
          f"{expert_info['outcome']} after {expert_info['step']} steps")
    return {"timesteps": model.num_timesteps, "return": total, "outcome": info["outcome"]}


if __name__ == "__main__":
    main()
