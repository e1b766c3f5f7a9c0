#!/usr/bin/env python3
"""sb3-contrib's MaskablePPO on pherl's small blocked highway, through pherl.sb3.SB3VecEnv.

The multi-agent form (one sub-env per slot, one policy shared by every vehicle), as
`sb3_ppo.py`, but MaskablePPO reads `SB3VecEnv.action_masks()` (through `env_method(
"action_masks")`) and never samples a masked action; evaluation masks the same way.
The task, the held-out evaluation and the run record are `common.py`'s. Needs torch,
SB3 and sb3-contrib; after `scripts/test`:

    PYTHONPATH=target/scripts-test/real-site $(scripts/real-venv)/bin/python \\
        examples/python/maskable_ppo.py --total-steps 1000000 --seed 1

Seeded end to end as `sb3_ppo.py` (whose training and evaluation code this reuses);
`--json PATH` writes the run's record for `learning_table.py`.
"""

from __future__ import annotations

from sb3_ppo import parser, train_and_evaluate


def main():
    from sb3_contrib import MaskablePPO

    args = parser(__doc__, 1_000_000).parse_args()
    train_and_evaluate(args, MaskablePPO, "maskable_ppo", masked=True)


if __name__ == "__main__":
    main()
