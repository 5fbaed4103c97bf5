"""Read shipped CMU M100 flight logs, find their phases and replay them with the dji-m100 preset.

    python examples/replay_m100.py [FOLDER]      # default: tests/data/cmu-m100 of this project

Prints each flight's phases and the energy the calibrated model predicts from the logged motion
(kinematics replay) against the energy measured on the battery. These six flights were part of the
preset's calibration, so the figures are in-sample; the held-out errors are in docs/energy.md.
Data: Rodrigues et al. 2021, doi:10.1184/R1/12683453 (CC BY 4.0), Scientific Data 8, 155 (2021).
"""

import sys
from pathlib import Path

from groundplanner.energy.calibrate import predict_kinematics
from groundplanner.errors import InputError
from groundplanner.logs.cmu_csv import read_cmu_csv, read_cmu_parameters
from groundplanner.logs.segments import segment_flight
from groundplanner.vehicles import load_vehicle

folder = Path(sys.argv[1]) if len(sys.argv) > 1 else Path(__file__).resolve().parents[1] / "tests" / "data" / "cmu-m100"
params = read_cmu_parameters(folder / "parameters.csv")
vehicle = load_vehicle("dji-m100")
for path in sorted(folder.glob("*.csv.gz"), key=lambda p: int(p.name.split(".")[0])):
    fid = path.name.split(".")[0]
    log = read_cmu_csv(path, params.get(fid))
    segs = segment_flight(log)
    phases = " ".join(f"{p.kind}({p.duration_s:.0f}s)" for p in segs.phases) or "motors never on"
    print(f"flight {fid} ({params[fid]['route']}, payload {log.payload_kg:g} kg): {phases}")
    try:
        r = predict_kinematics(log, vehicle)
    except InputError as err:
        print(f"  not replayed: {err.message}")
        continue
    print(f"  motors-on {r.span_s[0]:.1f}-{r.span_s[1]:.1f} s: measured {r.measured_energy_j / 3600:.2f} Wh, "
          f"predicted {r.predicted_energy_j / 3600:.2f} Wh ({100 * r.error_fraction:+.1f} %), "
          f"mean wind {r.wind_en_mps[0]:+.1f} E {r.wind_en_mps[1]:+.1f} N m/s")
