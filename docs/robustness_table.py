"""Generate the bad-input table of docs/robustness.md by running each command.

    .venv/bin/python docs/robustness_table.py > table.md

Runs in a scratch folder (vesph-robustness in the system temp folder, removed first) so the messages show short
relative paths. The read-only and disk-full rows mount small tmpfs folders and need root (they
are left out otherwise). Each vesph run is the coarse dx = 2 mm drop for at most a few hundred
steps.
"""

import os
import shlex
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import h5py

VESPH = str(Path(sys.executable).with_name("vesph"))
SCRATCH = Path(tempfile.gettempdir()) / "vesph-robustness"
TINY = "--set numerics.dx=2e-3 --set 'drop.center=[0,0,0.0125]' --set numerics.threads=1"
SHORT = f"{TINY} --set run.t_end=0.004 --set run.output_every=1e-4 --quiet"
rows = []


def sh(cmd, shown=None, what=""):
    p = subprocess.run(cmd, shell=True, cwd=SCRATCH, capture_output=True, text=True)
    lines = [ln for ln in p.stderr.splitlines() if ln.strip()] or p.stdout.splitlines()[-1:]
    msg = " / ".join(lines)
    rows.append((what, shown or cmd.replace(VESPH, "vesph"), p.returncode, msg))
    return p


def damaged_run(name, damage):
    shutil.copytree(SCRATCH / "good", SCRATCH / name)
    damage(SCRATCH / name / "checkpoint.h5")
    return name


def main():
    shutil.rmtree(SCRATCH, ignore_errors=True)
    SCRATCH.mkdir()
    (SCRATCH / "bad.toml").write_text('[fluid\nrho0 = 1000.0\n')
    (SCRATCH / "typo.toml").write_text('[fluid]\nrho = 1000.0\n')
    (SCRATCH / "string.toml").write_text('[numerics]\ndx = "fine"\n')
    v = VESPH
    sh(f"{v} run bad.toml", what="malformed TOML")
    sh(f"{v} run typo.toml", what="unknown key (file)")
    sh(f"{v} run drop-ptt {SHORT} --set fluid.rho=1000", what="unknown key (--set)")
    sh(f"{v} run drop-ptt {SHORT} --set section.key=1", what="unknown section")
    sh(f"{v} run string.toml", what="wrong type (file)")
    sh(f"{v} run drop-ptt {SHORT} --set numerics.layers=3", what="key in the wrong section")
    sh(f"{v} run drop-ptt {SHORT} --set wall.layers=2.5", what="wrong type (--set)")
    sh(f"{v} run drop-ptt {SHORT} --set drop.center=[0,0]", what="wrong vector length")
    sh(f"{v} run drop-ptt {SHORT} --set fluid.model=maxwell", what="unknown model")
    for key, val, what in [("fluid.eta_s", "0", "zero solvent viscosity"),
                           ("fluid.eta_s", "-0.4", "negative viscosity"),
                           ("fluid.eta_p", "0", "zero polymer viscosity (viscoelastic model)"),
                           ("fluid.rho0", "0", "zero density"),
                           ("fluid.rho0", "-1000", "negative density"),
                           ("numerics.dx", "0", "zero dx"),
                           ("numerics.dx", "-1e-3", "negative dx"),
                           ("numerics.dt", "0", "zero dt"),
                           ("numerics.dt", "-1e-5", "negative dt"),
                           ("fluid.lambda1", "0", "zero relaxation time"),
                           ("fluid.epsilon", "-0.1", "epsilon < 0"),
                           ("fluid.eta_s", "nan", "not finite"),
                           ("drop.center", "[0,0,0.005]", "drop intersecting the wall"),
                           ("drop.center", "[0.025,0,0.04]", "drop overhanging the wall"),
                           ("numerics.dt", "1e-3", "absurd dt (> 10x the smallest bound)")]:
        sh(f"{v} run drop-ptt {SHORT} --set {key}={val}", what=what)
    sh(f"{v} run drop-oldroyd-b {SHORT} --set fluid.epsilon=0.25", what="epsilon > 0 for oldroyd-b")
    sh(f"{v} run drop-ptt {TINY} --set numerics.dt=2e-4 --set run.t_end=0.0004 "
       "--set run.output_every=2e-4 --quiet --out warn", what="dt over a stability bound (a warning; the run goes on)")
    sh(f"{v} run drop-ptx {SHORT}", what="unknown preset")
    sh(f"{v} show drop-pt", what="unknown preset (show)")
    sh(f"{v} run nowhere/case.toml {SHORT}", what="missing case file")
    # output folders
    (SCRATCH / "full").mkdir()
    (SCRATCH / "notes").mkdir()
    (SCRATCH / "notes" / "mine.txt").write_text("x")
    sh(f"{v} run drop-ptt {SHORT} --out notes", what="non-empty output folder")
    sh(f"{v} run drop-ptt {SHORT} --out bad.toml/run", what="output path under a file")
    ro = SCRATCH / "ro"
    ro.mkdir()
    if subprocess.run(["mount", "-t", "tmpfs", "-o", "ro,size=100k", "tmpfs", str(ro)],
                      capture_output=True).returncode == 0:
        sh(f"{v} run drop-ptt {SHORT} --out ro/run", what="read-only file system")
        subprocess.run(["umount", str(ro)])
    if subprocess.run(["mount", "-t", "tmpfs", "-o", "size=700k", "tmpfs", str(SCRATCH / "full")],
                      capture_output=True).returncode == 0:
        sh(f"{v} run drop-ptt {SHORT} --out full/run", what="disk full (700 kB: the first snapshot fits, the checkpoint does not)")
        subprocess.run(["umount", str(SCRATCH / "full")])
    # checkpoints
    sh(f"{v} run drop-ptt {TINY} --set run.t_end=0.002 --set run.output_every=1e-4 "
       "--set run.checkpoint_every=2e-4 --quiet --out good", what="(setup: a good run)")
    rows.pop()

    def edit(fn):
        def damage(p):
            with h5py.File(p, "r+") as f:
                fn(f)
        return damage

    def short_x(f):
        x = f["x"][()]
        del f["x"]
        f["x"] = x[:-1]

    def fmt(f):
        f.attrs["vesph_checkpoint_format"] = 2

    for name, damage, what in [
            ("garbage", lambda p: p.write_bytes(os.urandom(4096)), "corrupt checkpoint (random bytes)"),
            ("truncated", lambda p: p.write_bytes(p.read_bytes()[:60000]), "truncated checkpoint"),
            ("foreign", lambda p: h5py.File(p, "w").close(), "foreign HDF5 file"),
            ("missing", edit(lambda f: f.__delitem__("dtau")), "missing dataset"),
            ("shape", edit(short_x), "wrong shape"),
            ("version", edit(fmt), "incompatible format version"),
            ("absent", lambda p: p.unlink(), "no checkpoint")]:
        sh(f"{v} resume {damaged_run(name, damage)}", what=what)
    shutil.copytree(SCRATCH / "good", SCRATCH / "edited")
    case = SCRATCH / "edited" / "case.toml"
    case.write_text(case.read_text().replace("t_end = 0.002", "t_end = 0.003"))
    sh(f"{v} resume edited", what="case.toml edited after the run")
    sh(f"{v} resume nowhere", what="not a run folder")
    sh(f"{v} resume good", what="resume of a finished run")
    shutil.copytree(SCRATCH / "good", SCRATCH / "extended")
    sh(f"{v} resume extended --set run.t_end=0.001",
       what="resume --set run.t_end before the part already computed")
    sh(f"{v} resume extended --set numerics.dx=1e-3", what="resume --set of a key other than run.t_end")
    sh(f"{v} resume extended --set run.t_end=0.003 --quiet",
       what="a finished run extended (resume --set run.t_end)")
    # blow-up and signals
    sh(f"{v} run drop-ptt {TINY} --set numerics.dt=4.8e-4 --set run.t_end=0.01 "
       "--set run.output_every=4.8e-4 --quiet --out blowup", what="blow-up (dt 5x the acoustic bound)")
    for sig in (signal.SIGINT, signal.SIGTERM):
        out = f"sig{sig.name}"
        cmd = [VESPH, *shlex.split(f"run drop-ptt {TINY} --set run.t_end=0.05 --quiet --out {out}")]
        p = subprocess.Popen(cmd, cwd=SCRATCH, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                             text=True)
        while not (SCRATCH / out / "checkpoint.h5").exists():
            time.sleep(0.05)
        time.sleep(1.0)
        p.send_signal(sig)
        _, err = p.communicate()
        shown = f"vesph run drop-ptt ... --out {out}, then kill -{sig.name[3:]} after 1 s"
        rows.append((f"{sig.name} during a run", shown, p.returncode, err.strip()))
    print("| input | command | exit | message |")
    print("|---|---|---|---|")
    for what, cmd, rc, msg in rows:
        cmd = cmd.replace(TINY, "$TINY").replace(" --set run.t_end=0.004 --set run.output_every=1e-4 --quiet", " ...")
        print(f"| {what} | `{cmd}` | {rc} | {_md(msg)} |")


def _md(text):
    return "`" + text.replace("|", "\\|").replace("`", "'") + "`"


if __name__ == "__main__":
    main()
