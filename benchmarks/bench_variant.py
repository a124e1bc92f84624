"""One `vesph bench drop-ptt` row (20 steps x 3 blocks, 5 warm-up) for a variant of the pair loops:

    python benchmarks/bench_variant.py HALF_PAIRS DX [SKIN]

HALF_PAIRS: numerics.half_pairs (none: the full-list passes, momentum: the default on the CPU,
all: the gradient pass too). SKIN: the Verlet skin as a fraction of 2h (simulation.SKIN_FRACTION).
Never gates CI.
"""
import sys

from vesph import bench, simulation

var, dx = sys.argv[1], float(sys.argv[2])
if len(sys.argv) > 3:
    simulation.SKIN_FRACTION = float(sys.argv[3])
r = bench.run_bench("drop-ptt", dx, steps=20, repeat=3, warmup=5,
                    overrides=[f"numerics.half_pairs={var}"])
print(var, sys.argv[3:], bench.format_table([r]).splitlines()[1], "builds", r.neighbour_builds)
