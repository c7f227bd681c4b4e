"""The crosswalk scenario on highway-env (`numerla/Crosswalk-v0`).

* `env`: `CrosswalkEnv`, the gymnasium environment, and `ACTIONS` (index -> throttle);
* `behaviours`: the pedestrian mode registry (`BEHAVIOURS`, `register_behaviour`);
* `scene`: the road, car, pedestrian, signal light and zebra, and the geometry constants;
* `render`: the drawing on highway-env's viewer;
* `registration`: the gymnasium registration (done by `import runtime`).

It needs the [sim] extra (gymnasium, highway-env); without it, importing it says which
`pip install` to run.
"""

from numerla_dsl.extras import require

require("the crosswalk environment (runtime.scenarios.crosswalk)", "gymnasium", "highway_env")
