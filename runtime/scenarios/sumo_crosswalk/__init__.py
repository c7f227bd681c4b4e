"""The crosswalk scenario on Eclipse SUMO (`numerla/SumoCrosswalk-v0`, the extra `numerla[sumo]`).

* `network`: the plain-XML network sources (`network/`) and their cached `netconvert` build;
* `env`: `SumoCrosswalkEnv`, the gymnasium environment on libsumo (or TraCI);
* `render`: the matplotlib top view (`render_mode="rgb_array"` or `"human"`);
* `registration`: the gymnasium registration (done by `import runtime`).
"""
