"""Machine-checked safety: the rules against the declared dynamics (`numerla verify`).

| code   | module         | contract (unsat iff ...)                                          |
|--------|----------------|-------------------------------------------------------------------|
| SSC109 | `inductive`    | the invariant (or `safe`) is preserved by every step              |
| SSC111 | `containment`  | every initial mode lies in the invariant                          |
| SSC112 | `containment`  | the invariant holds no unsafe mode                                |
| SSC113 | `pipeline`     | (sat iff) `init` holds for some mode                              |
| SSC114 | `pipeline`     | the model is complete (dynamics, init, hazard or safe)            |
| SSC115 | `bmc`          | no run from `init` reaches an unsafe mode within the horizon      |
| SSC116 | `pipeline`     | not proved and no counterexample (unknown)                        |

`encode` builds one transition (the ruleset's first-match decision from `analysis/smt.py`, the
dynamics' terms) per step; `kinduction` proves `safe` for every horizon where k steps suffice;
`evaluate` is the exact reference semantics of the model; `trace` reads counterexamples;
`pipeline.verify` orders the checks into a verdict. Importing this package does not import z3.
"""
