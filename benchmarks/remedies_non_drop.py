"""What the drop's isotropy remedies (docs/isotropy.md) do to the cases without a drop: the
start-up Poiseuille channel (validation case 3, Oldroyd-B, consistent set-up, alpha = 0.2) and
the hydrostatic layer (case 4, delta = 0), each with the scheme's own choice and with the remedy
forced on. The vesph scheme leaves the channel and the layer the lattice, eq. 14 in components and
no shifting (vesph.case, ISOTROPY_OFF_WITHOUT_DROP, PRINCIPAL_OFF_FOR_NORMAL).

    python benchmarks/remedies_non_drop.py [--cache FOLDER] [--channel-cells 30] [--layer-cells 10]
        [--only channel|layer]

Prints a markdown table: the centreline L2 error / U0 over 0-2 s against Waters & King (1970)
and the largest layer-mean pressure error / (rho0 g H) at t = 0.3 s. Shifting needs a speed U
where there is no drop: the channel's U0, the layer's sqrt(g H).
"""

import argparse
import math

from vesph.validation import hydrostatic as HS
from vesph.validation import poiseuille as P


def channel_rows(n_cells, cache):
    base = dict(P.SETUPS["consistent"])
    runs = {
        "scheme's choice (components, no shifting)": {},
        "shifting forced, A = 2, U = U0": {"shifting": 2.0, "shifting_speed": P.U0},
        "principal axes forced (components 'all')": {"artificial_stress_components": "all",
                                                     "artificial_stress_frame": "principal"},
    }
    for label, extra in runs.items():
        res = P.run_config("oldroyd-b", n_cells, 0.2, cache=cache, extra={**base, **extra})
        e = P.errors(res, "oldroyd-b")
        yield (f"| channel, Oldroyd-B, H/dx = {n_cells} | {label} | centreline L2 "
               f"{100 * e['centre_l2']:.2f}% (filtered {100 * e['centre_l2_filtered']:.2f}%), "
               f"peak {e['peak']:.3f} U0 at {e['peak_t']:.3f} s | {res['wall_s']:.0f} |")


def layer_rows(n_cells, cache):
    speed = math.sqrt(HS.GRAVITY * HS.H)
    runs = {
        "scheme's choice (components, no shifting: as before)": {},
        "principal axes forced": {"artificial_stress_frame": "principal"},
        "principal + shifting forced, A = 2, U = sqrt(g H)": {"artificial_stress_frame": "principal",
                                                               "shifting": 2.0,
                                                               "shifting_speed": speed},
    }
    for label, extra in runs.items():
        res = HS.run_config(n_cells, extra, cache=cache)
        e = HS.errors(res, HS.layer_case(n_cells, HS.T_END, {**HS.LAYER_NUMERICS, **extra}))
        yield (f"| layer, H/dx = {n_cells} | {label} | max layer p error "
               f"{100 * e['p_max_error']:.2f}% (below the top layer "
               f"{100 * e['p_max_error_below_top']:.2f}%), late max speed "
               f"{e['late_max_speed']:.2g} m/s, {e['n_below_wall']} below the wall | "
               f"{res['wall_s']:.0f} |")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cache", default=None, help="folder for the runs' npz (reused if present)")
    ap.add_argument("--channel-cells", type=int, default=30)
    ap.add_argument("--layer-cells", type=int, default=10)
    ap.add_argument("--only", choices=["channel", "layer"], default=None)
    a = ap.parse_args(argv)
    print("| case | remedies | error | wall s |")
    print("|---|---|---|---|")
    if a.only != "channel":
        for row in layer_rows(a.layer_cells, a.cache):
            print(row, flush=True)
    if a.only != "layer":
        for row in channel_rows(a.channel_cells, a.cache):
            print(row, flush=True)


if __name__ == "__main__":
    main()
