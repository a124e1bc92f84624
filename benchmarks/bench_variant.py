"""One `vesph bench drop-ptt` row (20 steps x 3 blocks, 5 warm-up) for a variant of the pair loops:

    python benchmarks/bench_variant.py VARIANT DX [SKIN]

VARIANT: full (Simulation.half_pairs off: the full-list momentum pass), half (the default),
halfgrad (half pairs in the gradient pass too), main (leave the code as it is, e.g. another
checkout on PYTHONPATH). SKIN: the Verlet skin as a fraction of 2h (simulation.SKIN_FRACTION).
Never gates CI.
"""
import sys, json
from dataclasses import asdict
from vesph import simulation, bench
var, dx = sys.argv[1], float(sys.argv[2])
if var != "main":
    simulation.Simulation.half_pairs = var in ("half", "halfgrad")
    simulation.Simulation.half_pairs_gradient = var == "halfgrad"
if len(sys.argv) > 3:
    simulation.SKIN_FRACTION = float(sys.argv[3])
r = bench.run_bench("drop-ptt", dx, steps=20, repeat=3, warmup=5)
print(var, sys.argv[3:] , bench.format_table([r]).splitlines()[1], "builds", r.neighbour_builds)
