"""The IK core: one home per concept.

- `result`: `Status` (with its integer codes), `History`, `IKResult`;
- `options`: every solve keyword checked once into `Options`; the compiled loop's named slots;
- `rules`: the decisions of the loop (acceptance, reversal guard, stall, after a stall, status);
- `methods`: one file per method (its formula, its compiled step, its options); the registry;
- `redundancy`: the secondary objectives and the null-space projection;
- `reference`: the numpy loop (the readable statement of the algorithm, and the test oracle);
- `compiled`: the same loop in numba, for every task, one call per chunk of targets;
- `solve`: `solve()` and `velocity_ik()`; `mink`: mink as the reference solver.
"""
