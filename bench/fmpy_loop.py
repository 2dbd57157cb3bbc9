"""Steps per second of an fmpy FMU2Slave loop over the Brace FMU (setReal q, qd; getReal tau;
doStep), fed the FMU's own <M>_in.csv. Run by hand after a release build:

    .venv/bin/python bench/fmpy_loop.py [SCENARIO]

Packs the FMU with target/release/brace (or $CARGO_TARGET_DIR/release/brace) into a temporary
folder and prints one JSON line.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import fmpy
from fmpy.fmi2 import FMU2Slave
from fmpy.util import read_csv

REPO = Path(__file__).resolve().parent.parent


def main() -> None:
    scenario = sys.argv[1] if len(sys.argv) > 1 else "heavy-lift"
    target = Path(os.environ.get("CARGO_TARGET_DIR", REPO / "target"))
    brace = target / "release" / "brace"
    with tempfile.TemporaryDirectory() as tmp:
        fmu = Path(tmp) / f"{scenario}.fmu"
        subprocess.run([str(brace), "fmu", str(REPO / "robots" / "scenarios" / f"{scenario}.toml"), "-o", str(fmu)], check=True, capture_output=True)
        md = fmpy.read_model_description(str(fmu))
        unzipped = fmpy.extract(str(fmu), unzipdir=str(Path(tmp) / "u"))
        ident = md.coSimulation.modelIdentifier
        inputs = read_csv(str(Path(tmp) / f"{ident}_in.csv"))
        vr = {v.name: v.valueReference for v in md.modelVariables}
        in_names = [n for n in inputs.dtype.names if n != "time"]
        in_vrs = [vr[n] for n in in_names]
        out_vrs = [vr[n.replace("q.", "tau.", 1)] for n in in_names if n.startswith("q.")]
        rows = [[float(r[n]) for n in in_names] for r in inputs]
        times = [float(t) for t in inputs["time"]]
        h = float(md.defaultExperiment.stepSize)
        rates = []
        for _ in range(5):
            s = FMU2Slave(guid=md.guid, unzipDirectory=unzipped, modelIdentifier=ident, instanceName="bench")
            s.instantiate()
            s.setupExperiment(startTime=0.0)
            s.enterInitializationMode()
            s.exitInitializationMode()
            t0 = time.perf_counter()
            for t, row in zip(times, rows, strict=True):
                s.setReal(in_vrs, row)
                s.getReal(out_vrs)
                s.doStep(currentCommunicationPoint=t, communicationStepSize=h)
            rates.append(len(rows) / (time.perf_counter() - t0))
            s.terminate()
            s.freeInstance()
        rates.sort()
        print(json.dumps({"scenario": scenario, "fmpy_steps_per_s": round(rates[len(rates) // 2]), "steps_per_run": len(rows), "runs": len(rates)}))


if __name__ == "__main__":
    main()
