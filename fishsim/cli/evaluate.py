"""``fishsim evaluate``: seeded episodes of the stiffness-scheduling env per baseline policy.

The Gymnasium environments live in the top-level package ``envs``; the library never imports
it, so this command imports it only when it runs.
"""

from __future__ import annotations

import json
import math

import click

from fishsim.cli import app

_POLICIES = ("fixed", "random", "matched")


@app.command("evaluate", short_help="Evaluate the baseline policies on the stiffness env.")
@click.option("--episodes", type=click.IntRange(min=1), default=5, show_default=True, help="Episodes per policy.")
@click.option("--seed", type=int, default=0, show_default=True, help="First env seed (episode k uses seed + k).")
@click.option("--duration", type=float, default=10.0, show_default=True, help="Episode duration (s).")
@click.option("--policy", "policies", type=click.Choice(_POLICIES), multiple=True,
              help="Policy to run (repeat the flag); default all three.")
@click.option("--power-cost-weight", type=float, default=0.1, show_default=True,
              help="Weight of the drive power in the reward (per W).")
@click.option("--json", "as_json", is_flag=True, help="Print JSON (SI units) instead of the table.")
def evaluate_command(episodes, seed, duration, policies, power_cost_weight, as_json):
    """Mean return, forward speed (m/s) and drive power (W), with spread, of FixedForce,
    RandomForce and MatchedForce on fishsim/StiffnessScheduling-v0."""
    for name, value in (("--duration", duration), ("--power-cost-weight", power_cost_weight)):
        if not math.isfinite(value) or value < 0 or (name == "--duration" and value == 0):
            raise click.BadParameter(f"{name} must be a finite number {'> 0' if name == '--duration' else '>= 0'}, "
                                     f"got {value}")
    try:
        from envs.evaluate import evaluate, format_table, summaries_to_json
    except ImportError as exc:  # pragma: no cover - only when envs is not installed with fishsim
        raise click.ClickException(f"the envs package is not importable ({exc}); install fishsim with its envs") from None
    summaries = evaluate(policies or _POLICIES, episodes, seed,
                         {"episode_duration": duration, "power_cost_weight": power_cost_weight})
    if as_json:
        click.echo(json.dumps(summaries_to_json(summaries), indent=2))
    else:
        click.echo(format_table(summaries))
